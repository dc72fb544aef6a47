"""The sensitivity analysis's parameters and its record: ``DIR/sensitivity.json``, written when the settings
are run (:mod:`~fatigue_auction.validation.campaign.sensitivity`) and read by their summary and report
(:mod:`~fatigue_auction.validation.analysis.sensitivity`); one setting's directory is ``DIR/<param>=<value>/``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# param name -> (scenario key, what the value means)
PARAMS: dict[str, tuple[str, str]] = {
    "fatigue_rate": ("fatigue.rate_scale", "multiplier of the fatigue FMUs' fatigue rate"),
    "w1": ("auction.w1", "robot time weight"),
    "w2": ("auction.w2", "robot energy weight"),
    "w3": ("auction.w3", "human fatigue weight"),
    "w4": ("auction.w4", "human complexity weight"),
    "frequency": ("episode.frequency_hz", "auction / communication frequency (Hz)"),
}
RELATIVE_STEP = 0.10  # default settings of the rates and weights: nominal and +-10 %
PLAN_FILE = "sensitivity.json"


class SensitivityError(ValueError):
    """A sensitivity analysis that cannot run as asked; the message names the option or key."""


@dataclass(frozen=True)
class Setting:
    """One value of the parameter: the scenario key it sets and the cycles its episodes run."""

    param: str
    value: float
    key: str
    cycles: int

    @property
    def name(self) -> str:
        """The setting's directory name, ``<param>=<value>``."""
        return f"{self.param}={value_label(self.value)}"


def value_label(value: float) -> str:
    """A setting's value as its directory name writes it (12 significant digits)."""
    return f"{value:.12g}"


def write_plan(out: Path, param: str, nominal: float, duration_s: float, settings: Sequence[Setting]) -> None:
    """Record the analysis of ``param`` (``nominal``, ``duration_s`` of simulated time per episode, the
    ``settings``) in ``sensitivity.json``; a directory holding another parameter's is refused."""
    path = out / PLAN_FILE
    record: dict[str, Any] = {
        "param": param,
        "key": PARAMS[param][0],
        "nominal": nominal,
        "duration_s": duration_s,
        "settings": [{"name": s.name, "value": s.value, "cycles": s.cycles} for s in settings],
    }
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("param") != param or old.get("nominal") != nominal:
            raise SensitivityError(
                f"{out}: holds a sensitivity analysis of {old.get('param')} (nominal "
                f"{old.get('nominal')}); write this one to another --out directory"
            )
        known = {s["name"]: s for s in old.get("settings", [])}
        for s in record["settings"]:
            if s["name"] in known and known[s["name"]]["cycles"] != s["cycles"]:
                raise SensitivityError(
                    f"{out / s['name']}: was run with {known[s['name']]['cycles']} cycles, "
                    f"this run asks {s['cycles']}; write to another --out directory"
                )
        # Settings of an earlier run stay part of the analysis (a rerun may add values).
        merged = {**known, **{s["name"]: s for s in record["settings"]}}
        record["settings"] = sorted(merged.values(), key=lambda s: s["value"])
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(path)


def read_plan(out: str | Path) -> dict[str, Any]:
    path = Path(out) / PLAN_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SensitivityError(
            f"{path}: not found (not a directory written by 'fatigue-auction sensitivity')"
        ) from None
