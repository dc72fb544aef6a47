"""The sensitivity analysis's summaries and report, from the settings' campaigns alone.

:func:`summarise` writes ``DIR/sensitivity.parquet``: one row per setting x method x metric (``param, value,
method, metric, mean, sd, n``); :func:`write_sensitivity_report` writes ``DIR/sensitivity.html`` (and
``.md``): a section per metric with its curve, a table and the study's < 3 % claim checked. The campaigns are
planned and run by :mod:`fatigue_auction.validation.campaign.sensitivity` (their record:
:mod:`~fatigue_auction.validation.campaign.sensitivity_plan`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from fatigue_auction.validation.campaign.sensitivity_plan import PARAMS, RELATIVE_STEP, read_plan, value_label

if TYPE_CHECKING:  # the report modules load matplotlib: only when a report is built
    from fatigue_auction.validation.analysis.report import Report, Section

CLAIM_PCT = 3.0  # the study: performance varies by less than 3 % across +-10 % changes
METRICS = (
    ("active_cycles_per_min", "throughput: robot-active cycles/min"),
    ("tasks_per_min", "throughput: completed tasks/min"),
    ("mean_fatigue", "mean fatigue per cycle"),
    ("collision_free_pct", "collision-free cycles (%)"),
    ("separation_compliance_pct", "separation-compliant cycles (%)"),
    ("robot_utilisation_pct", "robot utilisation (%)"),
)
SUMMARY_FILE = "sensitivity.parquet"
REPORT_STEM = "sensitivity"
COLUMNS = ["param", "value", "method", "metric", "mean", "sd", "n"]


def summarise(out: str | Path) -> pd.DataFrame:
    """Mean, sd and n of every metric per setting and method, from the settings' campaigns; written to
    ``DIR/sensitivity.parquet`` and returned."""
    from fatigue_auction.validation.analysis.stats import describe_table
    from fatigue_auction.validation.campaign.results import read_episodes

    out = Path(out)
    plan = read_plan(out)
    metrics = [m for m, _ in METRICS]
    frames = []
    for s in plan["settings"]:
        episodes = read_episodes(out / s["name"]) if (out / s["name"]).exists() else pd.DataFrame()
        if episodes.empty:
            continue
        methods = sorted(episodes["method"].unique())
        have = [m for m in metrics if m in episodes.columns]
        d = describe_table(episodes, have, methods)
        frames.append(d.assign(param=plan["param"], value=float(s["value"]))[COLUMNS])
    frame = (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=COLUMNS)).astype(
        {"param": str, "value": float, "method": str, "metric": str, "mean": float, "sd": float, "n": int}
    )
    tmp = out / f".{SUMMARY_FILE}.tmp"
    frame.to_parquet(tmp, index=False)
    tmp.replace(out / SUMMARY_FILE)
    return frame


# ------------------------------------------------------------------------------------------ analysis


def relative_changes(frame: pd.DataFrame, nominal: float) -> pd.DataFrame:
    """Per row of ``frame`` (a sensitivity summary), the parameter's change from ``nominal`` and the metric's
    change from its mean at the nominal setting of the same method, both in %; ``at_step``: the setting is
    nominal +-10 %. NaN change where the nominal setting was not run."""
    base = frame[frame["value"].map(value_label) == value_label(nominal)].set_index(["method", "metric"])["mean"]
    out = frame.copy()
    ref = [base.get((m, k), math.nan) for m, k in zip(frame["method"], frame["metric"], strict=True)]
    out["param_change_pct"] = (frame["value"] / nominal - 1.0) * 100.0 if nominal else math.nan
    out["change_pct"] = [
        (x / r - 1.0) * 100.0 if r and math.isfinite(r) else math.nan for x, r in zip(frame["mean"], ref, strict=True)
    ]
    out["at_step"] = (out["param_change_pct"].abs() - RELATIVE_STEP * 100.0).abs() < 1e-6
    return out


@dataclass(frozen=True)
class ClaimCheck:
    metric: str
    tested: bool
    holds: bool
    worst_pct: float  # the largest |change| at +-10 % over methods and both directions
    worst: str  # which method and setting

    def sentence(self) -> str:
        if not self.tested:
            return (
                f"The study's claim (< {CLAIM_PCT:g} % change across ±10 % changes) is not tested here: no "
                f"setting is the nominal value ±10 % with the nominal setting run beside it."
            )
        verdict = "holds" if self.holds else "does not hold"
        return (
            f"At ±10 % the largest change of the mean is {self.worst_pct:.2f} % ({self.worst}): the study's "
            f"claim of < {CLAIM_PCT:g} % {verdict} for this metric."
        )


def check_claim(changes: pd.DataFrame, metric: str) -> ClaimCheck:
    rows = changes[(changes["metric"] == metric) & changes["at_step"] & changes["change_pct"].notna()]
    if rows.empty:
        return ClaimCheck(metric, False, False, math.nan, "")
    worst = rows.iloc[int(rows["change_pct"].abs().to_numpy().argmax())]  # (the first of equal maxima)
    size = abs(float(worst["change_pct"]))
    return ClaimCheck(
        metric, True, size < CLAIM_PCT, size, f"{worst['method']} at {worst['param']} = {value_label(worst['value'])}"
    )


# ------------------------------------------------------------------------------------------ report


def _metric_blocks(
    frame: pd.DataFrame, changes: pd.DataFrame, plan: Mapping[str, Any], metric: str, label: str
) -> list:
    from fatigue_auction.validation.analysis import figures
    from fatigue_auction.validation.analysis.report import Image, Table, Text, fmt

    param = plan["param"]
    rows = changes[changes["metric"] == metric].sort_values(["method", "value"])
    if rows.empty:
        return [Text(f"{label}: no episode of these results has `{metric}`.")]
    blocks: list = [
        Image(
            f"sensitivity_{param}_{metric}",
            f"{label} against {param} ({PARAMS[param][1]}): mean over runs, band ±1 sd.",
            figures.png(figures.sensitivity_curve(rows[["method", "value", "mean", "sd"]], param, metric)),
        )
    ]
    table = pd.DataFrame(
        {
            param: [fmt(v) for v in rows["value"]],
            "change of " + param: [_signed_pct(v) for v in rows["param_change_pct"]],
            "method": rows["method"].tolist(),
            "n": [fmt(int(n)) for n in rows["n"]],
            "mean": [fmt(v) for v in rows["mean"]],
            "sd": [fmt(v) for v in rows["sd"]],
            "change from nominal": [_signed_pct(v) for v in rows["change_pct"]],
        }
    )
    blocks.append(
        Table(
            label,
            table,
            note=f"nominal {param} = {fmt(plan['nominal'])}; change from nominal: the "
            f"mean's relative change from the same method's mean at the nominal "
            f"setting.",
        )
    )
    blocks.append(Text(check_claim(changes, metric).sentence()))
    return blocks


def _signed_pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:+.2f} %"


def _intro(plan: Mapping[str, Any], frame: pd.DataFrame) -> list:
    from fatigue_auction.validation.analysis.report import Text

    param = plan["param"]
    settings = ", ".join(f"{value_label(s['value'])} ({s['cycles']} cycles)" for s in plan["settings"])
    runs = ", ".join(f"{m}: {int(n)}" for m, n in frame.groupby("method")["n"].min().items()) or "none"
    claims = [check_claim(relative_changes(frame, plan["nominal"]), m) for m, _ in METRICS]
    tested = [c for c in claims if c.tested]
    summary = (
        f"The study's claim of < {CLAIM_PCT:g} % variation across ±10 % changes holds for "
        f"{sum(c.holds for c in tested)} of {len(tested)} metrics tested"
        + (
            f" (not for: {', '.join(c.metric for c in tested if not c.holds)})."
            if not all(c.holds for c in tested)
            else "."
        )
        if tested
        else "No setting is nominal ±10 %: the study's < 3 % claim is not tested."
    )
    return [
        Text(
            f"Parameter `{param}` (scenario key `{plan['key']}`: {PARAMS[param][1]}), nominal "
            f"{value_label(plan['nominal'])}; settings: {settings}; {plan['duration_s']:g} s of simulated time "
            f"per episode. Each setting is a full co-simulation campaign in `{param}=<value>/` with the same "
            f"episode seeds (common random numbers); fewest episodes per setting and method: {runs}. "
            f"With few runs the changes include Monte Carlo noise (the mean's sd is about sd/√n)."
        ),
        Text(summary),
    ]


def build_sensitivity_report(out: str | Path) -> Report:
    """The sensitivity report of ``out``: an introduction, then one section per metric."""
    from fatigue_auction.validation.analysis.report import Report, Section

    out = Path(out)
    plan = read_plan(out)
    frame = _read_summary(out)
    changes = relative_changes(frame, plan["nominal"])
    sections = [Section("Sensitivity analysis", _intro(plan, frame))]
    for metric, label in METRICS:
        sections.append(Section(label, _metric_blocks(frame, changes, plan, metric, label)))
    return Report(f"fatigue-auction sensitivity: {plan['param']}", sections)


def sensitivity_section(out: str | Path) -> Section:
    """The whole analysis of ``out`` as one report Section (for ``build_report(..., extra=[...])``)."""
    from fatigue_auction.validation.analysis.report import Section

    report = build_sensitivity_report(out)
    blocks = list(report.sections[0].blocks)
    for section in report.sections[1:]:
        blocks += section.blocks
    return Section(f"Sensitivity analysis: {read_plan(out)['param']}", blocks)


def _read_summary(out: Path) -> pd.DataFrame:
    path = out / SUMMARY_FILE
    if not path.exists():
        return summarise(out)
    return pd.read_parquet(path)


def write_sensitivity_report(out: str | Path, markdown: bool = False) -> list[Path]:
    """Write ``DIR/sensitivity.html`` (and ``DIR/sensitivity.md`` with its figures in ``sensitivity_files/``)."""
    from fatigue_auction.validation.analysis.report import write_html, write_markdown

    out = Path(out)
    report = build_sensitivity_report(out)
    written = [write_html(report, out / f"{REPORT_STEM}.html")]
    if markdown:
        written.append(write_markdown(report, out / f"{REPORT_STEM}.md"))
    return written
