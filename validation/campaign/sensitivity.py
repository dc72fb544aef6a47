"""Sensitivity analysis: re-run the co-simulation with one parameter changed and compare the outcomes.

Every setting of the parameter is a campaign of its own in ``DIR/<param>=<value>/`` (the ordinary results
layout: it resumes, and ``fatigue-auction report`` reads it), run with the same episode seeds as every other
setting, so the settings are compared on the same product arrivals and task durations (common random
numbers). Nothing is perturbed after the fact: each setting is the real co-simulation with the changed
scenario key.

Parameters (:data:`~fatigue_auction.validation.campaign.sensitivity_plan.PARAMS`): ``fatigue_rate``
(``fatigue.rate_scale``, a multiplier of the project's fatigue FMUs' fatigue rate: F for 3CC-r, k for ma and
linear; recovery unchanged), the auction weights ``w1``-``w4`` (``auction.w1``...) and the
auction/communication ``frequency`` (``episode.frequency_hz``). The frequency settings keep the simulated time
equal: the cycles scale with f (2500 cycles at 10 Hz = 250 s are 1250 at 5 Hz and 5000 at 20 Hz).

``DIR/sensitivity.json`` records the analysis (parameter, nominal value, settings; written and read by
:mod:`~fatigue_auction.validation.campaign.sensitivity_plan`); ``DIR/sensitivity.parquet`` holds one row per
setting x method x metric (``param, value, method, metric, mean, sd, n``);
:mod:`fatigue_auction.validation.analysis.sensitivity` summarises the settings' campaigns and writes the
report from those alone.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from fatigue_auction.twin.scenario import Scenario, ScenarioError
from fatigue_auction.validation.campaign.sensitivity_plan import (
    PARAMS,
    RELATIVE_STEP,
    SensitivityError,
    Setting,
    value_label,
    write_plan,
)

FREQUENCIES_HZ = (5.0, 10.0, 20.0)  # the default frequency settings
DEFAULT_RUNS = 5  # Monte Carlo episodes per setting and method (the study: 100)
DEFAULT_METHODS = ("baseline", "paper")


@dataclass
class SensitivityResult:
    out: Path
    settings: list[Setting]
    summary: pd.DataFrame
    campaigns: dict[str, Any] = field(default_factory=dict)  # setting name -> CampaignResult

    @property
    def failed(self) -> int:
        return sum(len(c.failed) for c in self.campaigns.values())


# ------------------------------------------------------------------------------------------ planning


def _round(value: float) -> float:
    return float(value_label(value))  # 0.6 * 1.1 is 0.6600000000000001: the setting is 0.66


def nominal_value(scenario: Scenario, param: str) -> float:
    """The scenario's own value of ``param``."""
    check_param(param)
    section, key = PARAMS[param][0].split(".")
    return float(scenario.data[section][key])


def check_param(param: str) -> None:
    if param not in PARAMS:
        raise SensitivityError(f"--param: unknown parameter {param!r} (known: {', '.join(PARAMS)})")


def default_values(scenario: Scenario, param: str) -> list[float]:
    """Nominal and +-10 % for the rates and weights; 5, 10 and 20 Hz for the frequency."""
    if param == "frequency":
        return list(FREQUENCIES_HZ)
    nominal = nominal_value(scenario, param)
    return [_round(nominal * (1 - RELATIVE_STEP)), _round(nominal), _round(nominal * (1 + RELATIVE_STEP))]


def parse_values(text: str) -> list[float]:
    """``"0.54,0.6,0.66"`` -> floats; a clear error for an empty list, a non-number or a repeated value."""
    items = [t.strip() for t in text.split(",")]
    if not any(items):
        raise SensitivityError("--values: give at least one number, e.g. --values 0.54,0.6,0.66")
    values = []
    for item in items:
        try:
            value = float(item)
        except ValueError:
            raise SensitivityError(f"--values: {item!r} is not a number (give comma-separated numbers)") from None
        if not math.isfinite(value):
            raise SensitivityError(f"--values: {item!r} is not a finite number")
        values.append(value)
    return values


def plan_settings(
    scenario: Scenario, param: str, values: Sequence[float] | None = None, cycles: int | None = None
) -> list[Setting]:
    """The settings of ``param`` (default: :func:`default_values`), in increasing order. ``cycles`` are the
    episode's cycles at the scenario's nominal frequency (default ``episode.cycles``); a frequency setting
    runs as many cycles as keep the simulated time equal."""
    check_param(param)
    values = list(default_values(scenario, param) if values is None else values)
    if not values:
        raise SensitivityError("--values: give at least one value")
    if len({value_label(v) for v in values}) != len(values):
        raise SensitivityError(f"--values: a value is listed twice ({', '.join(map(value_label, values))})")
    if cycles is not None and cycles < 1:
        raise SensitivityError(f"--cycles: must be >= 1, got {cycles}")
    base_cycles = cycles or int(scenario.data["episode"]["cycles"])
    f_nominal = float(scenario.data["episode"]["frequency_hz"])
    key = PARAMS[param][0]
    settings = []
    for value in sorted(values):
        n = base_cycles
        if param == "frequency":
            if not value > 0:
                raise SensitivityError(f"--values: frequency {value_label(value)} Hz must be > 0")
            n = round(base_cycles * value / f_nominal)
            if n < 1:
                raise SensitivityError(
                    f"--values: at {value_label(value)} Hz the {base_cycles / f_nominal:g} s of "
                    f"simulated time are less than one cycle"
                )
        elif param == "fatigue_rate" and not value > 0:
            raise SensitivityError(
                f"--values: fatigue_rate {value_label(value)} must be > 0 (a multiplier of the fatigue rate)"
            )
        settings.append(Setting(param, float(value), key, n))
    return settings


def setting_scenario(scenario: Scenario, setting: Setting) -> Scenario:
    """The scenario with the setting's key changed (validated like any user scenario)."""
    return scenario.with_overrides({setting.key: setting.value}, label=setting.name)


def setting_options(setting: Setting, oracle: str) -> dict[str, Any]:
    return {"cycles": setting.cycles, "oracle": oracle}


def check_settings(scenario: Scenario, settings: Sequence[Setting], methods: Sequence[str], oracle: str) -> None:
    """Check every setting's scenario as a campaign would (no simulator yet), so a bad value fails now,
    naming its key."""
    from fatigue_auction.twin.methods import check_methods
    from fatigue_auction.validation.campaign.start import check_campaign

    try:
        check_methods(methods)
    except ValueError as exc:
        raise SensitivityError(f"--methods: {exc}") from None
    if len(set(methods)) != len(methods):
        raise SensitivityError(f"--methods: a method is listed twice ({', '.join(methods)})")
    if oracle not in ("highs", "off"):
        raise SensitivityError(f"--oracle: must be highs or off, got {oracle!r}")
    for setting in settings:
        try:
            check_campaign(setting_scenario(scenario, setting), methods, setting_options(setting, oracle))
        except ValueError as exc:  # (a ScenarioError names the key)
            raise SensitivityError(f"--values: {setting.name}: {exc}") from None


# ------------------------------------------------------------------------------------------ running


def run_sensitivity(
    scenario: Scenario,
    param: str,
    values: Sequence[float] | None = None,
    *,
    runs: int = DEFAULT_RUNS,
    cycles: int | None = None,
    methods: Sequence[str] = DEFAULT_METHODS,
    out: str | Path | None = None,
    workers: int | None = None,
    oracle: str = "highs",
    seed: int = 1,
    progress: bool = True,
    command: Sequence[str] | None = None,
) -> SensitivityResult:
    """Run ``runs`` episodes per setting and method, one campaign per setting under ``out`` (default
    ``sensitivity-<param>``), then write ``sensitivity.parquet``. Every input is checked before any work; a
    rerun resumes. Raises :class:`SensitivityError` for a bad input,
    :class:`~fatigue_auction.validation.campaign.engine.CampaignInterrupted` on Ctrl-C (finished episodes are kept)."""
    from fatigue_auction.validation.analysis.sensitivity import summarise
    from fatigue_auction.validation.campaign.engine import CampaignError
    from fatigue_auction.validation.campaign.start import start_campaign

    methods = list(methods)
    if runs < 1:
        raise SensitivityError(f"--runs: must be >= 1, got {runs}")
    if workers is not None and workers < 1:
        raise SensitivityError(f"--workers: must be >= 1, got {workers}")
    settings = plan_settings(scenario, param, values, cycles)
    check_settings(scenario, settings, methods, oracle)
    out = Path(out or f"sensitivity-{param}")
    f = settings[0].value if param == "frequency" else float(scenario.data["episode"]["frequency_hz"])
    write_plan(out, param, nominal_value(scenario, param), settings[0].cycles / f, settings)
    campaigns = {}
    for setting in settings:
        if progress:
            print(f"{setting.name}: {runs * len(methods)} episodes of {setting.cycles} cycles", file=sys.stderr)
        try:
            campaigns[setting.name] = start_campaign(
                setting_scenario(scenario, setting),
                methods,
                runs,
                seed,
                out / setting.name,
                setting_options(setting, oracle),
                workers=workers,
                progress=progress,
                command=command,
            )
        except (ScenarioError, CampaignError) as exc:
            raise SensitivityError(f"{setting.name}: {exc}") from None
    return SensitivityResult(out, settings, summarise(out), campaigns)
