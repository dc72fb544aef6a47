"""The table of the project's fatigue models (``models.toml``), read once into typed records.

Both the build (which folders, which FMI versions) and the set-up that turns a scenario into FMU units (which
parameters start an instance, scale its rate, pick its body region) read it here, so a model's names are
written once; a test checks the table against each model's FMI2.xml and FMI3.xml.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

__all__ = ["MODELS", "PARAMETER_TYPES", "ModelSpec", "load_models"]

HERE = Path(__file__).resolve().parent
TABLE = HERE / "models.toml"
PARAMETER_TYPES = ("float", "enum", "bool", "int")
ParameterType = Literal["float", "enum", "bool", "int"]


@dataclass(frozen=True)
class ModelSpec:
    """One model of the table (see the comments at the top of ``models.toml`` for each field)."""

    name: str
    folder: Path
    fmi: tuple[int, ...]
    per_region: bool
    region_parameter: str | None
    presets: tuple[str, ...]
    custom_parameters: tuple[str, ...]
    start_parameter: str
    rate_parameter: str
    parameters: Mapping[str, ParameterType]
    spread: Mapping[str, str]  # parameter a per-person spread draws -> the variable its value in use is read from
    worse_when: Mapping[str, str]  # spread parameter -> "higher" or "lower": the side that tires a person faster

    def unit_parameters(self, region: str, fatigue_start: float, rate_scale: float) -> dict[str, Any]:
        """The parameters of an instance for ``region`` that starts at ``fatigue_start`` with its fatigue rate
        scaled by ``rate_scale`` (the region preset first, as the FMU receives them)."""
        out: dict[str, Any] = {self.region_parameter: region} if self.region_parameter else {}
        out[self.start_parameter] = fatigue_start
        out[self.rate_parameter] = rate_scale
        return out

    def overridden(self, parameters: Mapping[str, Any]) -> str | None:
        """Why some of ``parameters`` (the user's, by name) would change nothing, naming the fix; None if all
        count. A preset overrides the custom parameters (3ccr: F, R, r without region = "custom")."""
        custom = [p for p in self.custom_parameters if p in parameters]
        # (custom parameters come with a region parameter: load_models checks it)
        if not custom or self.region_parameter is None or parameters.get(self.region_parameter) == self.presets[0]:
            return None
        region = parameters.get(self.region_parameter)
        preset = (
            f"{self.region_parameter} = {region!r} uses its preset's values"
            if region is not None
            else "without it each body region uses its preset's values"
        )
        return (
            f"{', '.join(custom)} of model {self.name!r} count only with {self.region_parameter} = "
            f"{self.presets[0]!r}; {preset} and yours would be ignored: also set {self.region_parameter} = "
            f"{self.presets[0]!r} (every body region then uses your {', '.join(self.custom_parameters)})"
        )


def load_models(path: str | Path = TABLE) -> dict[str, ModelSpec]:
    """The model table at ``path``, checked for shape (names of the parameters it refers to, their types)."""
    path = Path(path)
    with open(path, "rb") as f:
        table = tomllib.load(f)
    models = {}
    for name, entry in table.items():
        where = f"{path}: [{name}]"
        params = dict(entry["parameters"])
        bad = {p: t for p, t in params.items() if t not in PARAMETER_TYPES}
        if bad:
            raise ValueError(f"{where}: parameter types must be one of {', '.join(PARAMETER_TYPES)}, got {bad}")
        region = entry["region_parameter"] or None
        named = [entry["start_parameter"], entry["rate_parameter"]] + ([region] if region else [])
        missing = [p for p in named if p not in params]
        if missing:
            raise ValueError(f"{where}: {', '.join(missing)} not among its parameters")
        if bool(region) != bool(entry["presets"]):
            raise ValueError(f"{where}: presets need a region_parameter and a region_parameter needs presets")
        stray = [p for p in entry["custom_parameters"] if p not in params]
        if stray or (entry["custom_parameters"] and not region):
            raise ValueError(f"{where}: custom_parameters need a region_parameter and must be among its parameters")
        spread = dict(entry.get("spread", {}))
        odd = [p for p, var in spread.items() if p not in params or params[p] != "float" or not isinstance(var, str)]
        if odd:
            raise ValueError(f"{where}: spread: {', '.join(odd)} must be Float parameters, each naming a variable")
        worse = dict(entry.get("worse_when", {}))
        if set(worse) != set(spread) or not set(worse.values()) <= {"higher", "lower"}:
            raise ValueError(f'{where}: worse_when: must give each spread parameter "higher" or "lower"')
        models[name] = ModelSpec(
            name,
            HERE / entry["folder"],
            tuple(entry["fmi"]),
            bool(entry["per_region"]),
            region,
            tuple(entry["presets"]),
            tuple(entry["custom_parameters"]),
            entry["start_parameter"],
            entry["rate_parameter"],
            params,
            spread,
            worse,
        )
    return models


MODELS: dict[str, ModelSpec] = load_models()
