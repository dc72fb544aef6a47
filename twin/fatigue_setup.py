"""Which fatigue FMUs a human runs, with which parameters: from the scenario or a user's own FMU.

The project's models are those of the model table (``fmus/models.toml``): there, per model, whether it runs one
instance per body region a task loads (3CC-r with the region's Frey-Law preset, Ma) or one instance that
receives the largest load of the current task (the study's linear model, like a third-party FMU), and which
parameters start an instance at the scenario's f_h0 and scale its fatigue rate by the scenario's
``fatigue.rate_scale`` (for sensitivity analysis); a third-party FMU has no such parameter and ignores it, with
a warning when it is not 1. Any FMU takes the user's parameters (``[fatigue.parameters]``, ``--fmu-param`` over
them), checked before any episode runs: here against the model table (a parameter a preset would override), in
the preflight against the FMU's model description; the preflight also reports the FMU's advisory findings.

A per-person spread (``[human] parameter_spread``, :mod:`.spread`) multiplies the named parameters of each of a
human's units by the human's draws: the nominal value in use is read from an instance opened with the
scenario's parameters (the region's preset for 3CC-r, the variable the model table's ``spread`` names, at
rate_scale 1), so the preset table in the model's C source stays the one source of the numbers; a drawn
3CC-r parameter then runs under ``region = "custom"`` with the drawn value (rate_scale still applied on top).
"""

from __future__ import annotations

import functools
import hashlib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fatigue_auction.fmus.models import MODELS, ModelSpec
from fatigue_auction.twin.episode_config import HumanConfig
from fatigue_auction.twin.human import ALL_REGIONS, HumanFatigue
from fatigue_auction.twin.scenario import Scenario, ScenarioError
from fatigue_auction.twin.spread import ParameterSpread

SPREAD_KEY = "human.parameter_spread.parameters"


def fatigue_model(scenario: Scenario) -> tuple[ModelSpec, int]:
    """The scenario's project fatigue model (its entry in the model table) and FMI version, checked."""
    cfg = scenario.data["fatigue"]
    model, fmi = cfg["model"], cfg["fmi"]
    if model not in MODELS:
        raise ScenarioError(f"{scenario.source}: fatigue.model: must be one of {', '.join(MODELS)}, got {model!r}")
    spec = MODELS[model]
    if fmi not in spec.fmi:
        raise ScenarioError(f"{scenario.source}: fatigue.fmi: must be {' or '.join(map(str, spec.fmi))}, got {fmi!r}")
    return spec, fmi


def rate_scale(scenario: Scenario, fatigue_fmu: str | None = None) -> float:
    """The scenario's fatigue.rate_scale, checked; warns when a third-party FMU will ignore it."""
    scale = float(scenario.data["fatigue"]["rate_scale"])
    if not scale > 0:
        raise ScenarioError(f"{scenario.source}: fatigue.rate_scale: must be > 0, got {scale!r}")
    if fatigue_fmu and scale != 1.0:
        warnings.warn(
            f"fatigue.rate_scale = {scale:g} is ignored: the third-party FMU {Path(fatigue_fmu).name} "
            f"has no rate_scale parameter (only the project's FMUs do)",
            stacklevel=2,
        )
    return scale


def fmu_parameters(
    scenario: Scenario, fatigue_fmu: str | None = None, fmu_params: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The user's FMU parameters: the scenario's ``[fatigue.parameters]`` with ``--fmu-param`` over them, checked
    for kind and, for the project's model, against the model table (a parameter its preset would override)."""
    own = {k: v for k, v in scenario.data["fatigue"]["parameters"].items() if k != "_open"}
    for key, value in own.items():
        if isinstance(value, (list, dict)):
            raise ScenarioError(
                f"{scenario.source}: fatigue.parameters.{key}: must be a number, true/false or an "
                f"enumeration item, got {value!r}"
            )
    params = {**own, **(fmu_params or {})}
    if not fatigue_fmu:
        spec, _ = fatigue_model(scenario)
        why = spec.overridden(params)
        if why:
            given = [p for p in spec.custom_parameters if p in params]
            where = (
                "--fmu-param"
                if any(p in (fmu_params or {}) for p in given)
                else f"{scenario.source}: fatigue.parameters"
            )
            raise ScenarioError(f"{where}: {why}")
    return params


def spread_names(scenario: Scenario, fatigue_fmu: str | None = None) -> list[str]:
    """The parameters the scenario's ``[human] parameter_spread`` draws (none when its cv is 0), checked against
    the model table for the project's model (a third-party FMU's are checked against the FMU when it opens)."""
    spread = parameter_spread(scenario)
    if not spread.active:
        return []
    if fatigue_fmu:
        if not spread.parameters:
            raise ScenarioError(
                f"{scenario.source}: {SPREAD_KEY}: a third-party FMU's spread must name its parameters "
                f'(e.g. parameters = ["k"]): the project knows none of {Path(fatigue_fmu).name}\'s'
            )
        return list(spread.parameters)
    spec, _ = fatigue_model(scenario)
    # Any Float parameter but the ones the scenario sets itself (the start, the rate scale).
    known = [
        p for p, t in spec.parameters.items() if t == "float" and p not in (spec.start_parameter, spec.rate_parameter)
    ]
    names = list(spread.parameters) or list(spec.spread)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ScenarioError(
            f"{scenario.source}: {SPREAD_KEY}: {', '.join(map(repr, unknown))} not a parameter model "
            f"{spec.name!r} can spread (known: {', '.join(known)})"
        )
    return names


def worse_when(scenario: Scenario, fatigue_fmu: str | None, names: Sequence[str]) -> dict[str, str]:
    """Per spread parameter, the side ("higher" or "lower") on which a person tires faster: the model table's,
    which the shield's conservative model needs (a third-party FMU's, or a parameter the table does not rank,
    is not known: an error naming shield.model)."""
    known = {} if fatigue_fmu else dict(fatigue_model(scenario)[0].worse_when)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ScenarioError(
            f"{scenario.source}: shield.model: 'conservative' needs to know which way each spread parameter tires "
            f"a person faster, known for the project's models' {', '.join(known) or 'table parameters'} only, not "
            f"for {', '.join(map(repr, unknown))} (use shield.model = 'nominal', or spread those parameters)"
        )
    return {n: known[n] for n in names}


def parameter_spread(scenario: Scenario) -> ParameterSpread:
    """The scenario's ``[human] parameter_spread``, checked."""
    return scenario.section("human", HumanConfig).parameter_spread


def fmu_files(scenario: Scenario, fatigue_fmu: str | None) -> list[Path]:
    """The FMU files an episode loads (building the project's on first use, into the hashed cache)."""
    if fatigue_fmu:
        return [Path(fatigue_fmu)]
    from fatigue_auction.fmus.build import fmu_path

    spec, fmi = fatigue_model(scenario)
    return [fmu_path(spec.name, fmi)]


def human_fatigue(
    scenario: Scenario,
    regions: Sequence[str],
    f0: float,
    fatigue_fmu: str | None,
    fmu_map: str | None,
    isolate: bool,
    name: str,
    *,
    fmu_params: Mapping[str, Any] | None = None,
    interface: str | None = None,
    strict: bool = False,
    load_factor: float = 1.0,
    multipliers: Mapping[str, float] | None = None,
) -> HumanFatigue:
    """The human's fatigue units: ``interface`` ("cs", "me"; None: the FMU's Co-Simulation if it has one) and
    ``strict`` (refuse advisory findings) as ``--fmi-interface`` and ``--strict`` say. ``multipliers`` (the
    human's draws of a parameter spread, by parameter) multiply the nominal values of those parameters."""
    from fatigue_auction.fmus.runtime import open_fatigue_unit

    (path,) = fmu_files(scenario, fatigue_fmu)
    scale = rate_scale(scenario, fatigue_fmu)
    user = fmu_parameters(scenario, fatigue_fmu, fmu_params)
    if fatigue_fmu:
        params = user
        if multipliers:
            params = {
                **user,
                **drawn_parameters(scenario, path, fmu_map, user, {n: n for n in multipliers}, multipliers),
            }
        return HumanFatigue(
            [ALL_REGIONS],
            lambda r: open_fatigue_unit(
                path, fmu_map, params, f"{name}:{path.name}", isolate=isolate, interface=interface, strict=strict
            ),
            load_factor,
        )
    spec, _ = fatigue_model(scenario)
    per_region = list(regions) if spec.per_region else [ALL_REGIONS]

    def parameters(region: str) -> dict[str, Any]:
        params = {**spec.unit_parameters(region, f0, scale), **user}
        if not multipliers:
            return params
        nominal = {**params, spec.rate_parameter: 1.0}  # (the value in use before the scenario's rate scale)
        factors = dict(multipliers)
        custom = spec.region_parameter and any(n in spec.custom_parameters for n in factors)
        if custom:  # a preset would override the drawn values: custom, with the preset's values of the others
            factors = {**dict.fromkeys(spec.custom_parameters, 1.0), **factors}
        drawn: dict[str, Any] = drawn_parameters(
            scenario, path, None, nominal, {n: spec.spread.get(n, n) for n in factors}, factors
        )
        if custom:
            drawn[str(spec.region_parameter)] = spec.presets[0]
        return {**params, **drawn}

    return HumanFatigue(
        per_region,
        lambda r: open_fatigue_unit(
            path,
            None,
            parameters(r),
            f"{name}:{spec.name}:{r}",
            isolate=isolate,
            interface=interface,
            strict=strict,
        ),
        load_factor,
    )


def drawn_parameters(
    scenario: Scenario,
    path: Path,
    fmu_map: str | None,
    parameters: Mapping[str, Any],
    read: Mapping[str, str],
    multipliers: Mapping[str, float],
) -> dict[str, float]:
    """Each parameter of ``read`` (parameter -> the variable its value in use is read from) at its nominal value
    (an instance of ``path`` with ``parameters``) times its multiplier."""
    names = tuple(read)
    try:
        values = _values_in_use(path, fmu_map, tuple(sorted(parameters.items())), tuple(read[n] for n in names))
    except Exception as exc:  # an FMU without such a variable, or one that cannot be read
        raise ScenarioError(f"{scenario.source}: {SPREAD_KEY}: {path.name}: {exc}") from None
    return {n: multipliers[n] * v for n, v in zip(names, values, strict=True)}


@functools.lru_cache(maxsize=256)
def _values_in_use(path: Path, fmu_map: str | None, parameters: tuple, variables: tuple[str, ...]) -> tuple[float, ...]:
    """The values of ``variables`` in an instance of ``path`` set up with ``parameters``, read once per process
    (every episode of a campaign draws around the same nominal values)."""
    from fatigue_auction.fmus.local import open_in_process

    with open_in_process(path, fmu_map, dict(parameters), "nominal") as unit:
        got = unit.values(variables)
    return tuple(got[v] for v in variables)


@dataclass(frozen=True)
class Preflight:
    """What the preflight found: the FMU files an episode loads and the advisory findings about them."""

    paths: list[Path]
    advisories: dict[str, list[dict[str, str]]]  # FMU file name -> findings as plain records (for the manifest)


def preflight(scenario: Scenario, options: Mapping[str, Any]) -> Preflight:
    """Build the project's FMU once (not in every worker) and open the FMU once with the run's parameters,
    interface and strictness, so that a bad FMU or parameter fails before the campaign with the checks' full
    report; warns once per advisory finding."""
    from fatigue_auction.fmus.runtime import open_fatigue_unit

    fatigue_fmu = options.get("fatigue_fmu")
    paths = fmu_files(scenario, fatigue_fmu)
    rate_scale(scenario, fatigue_fmu)
    user = fmu_parameters(scenario, fatigue_fmu, options.get("fmu_params"))
    if not fatigue_fmu:
        spec, _ = fatigue_model(scenario)
        region = spec.presets[-1] if spec.presets else ""
        user = {**spec.unit_parameters(region, 0.0, 1.0), **user}
    with open_fatigue_unit(
        paths[0],
        options.get("fmu_map"),
        user,
        "preflight",
        interface=options.get("fmi_interface"),
        strict=bool(options.get("strict_fmu")),
    ) as unit:
        advisories = [f.as_record() for f in unit.advisories]
    names = spread_names(scenario, fatigue_fmu)
    if fatigue_fmu and names:  # a third-party FMU's spread names its own variables (the project's: the table's)
        drawn_parameters(
            scenario, paths[0], options.get("fmu_map"), user, {n: n for n in names}, dict.fromkeys(names, 1.0)
        )
    for record in advisories:
        warnings.warn(
            f"{paths[0].name}: advisory: {record['message']} [{record['code']}; {record['clause']}]", stacklevel=2
        )
    return Preflight(paths, {paths[0].name: advisories} if advisories else {})


def fmu_hashes(paths: Sequence[Path]) -> dict[str, str]:
    """SHA-256 of each FMU file, for the run manifest."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}
