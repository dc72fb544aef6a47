"""The report of an experiment: its cells compared, metric by metric, from the cells' campaigns alone.

:func:`summarise` writes ``OUT/experiment.parquet``: one row per cell x method x metric (``cell``, one column
per factor holding the cell's level as its name writes it, ``method, metric, n, mean, sd, ci_low, ci_high``)
for every numeric metric of the episode summary (the per-agent ``busy_pct_<agent>`` columns left out: the
humans' pseudonyms differ from campaign to campaign). :func:`write_experiment_report` writes
``OUT/report.html`` and ``OUT/report.md`` (its figures in ``OUT/report_files/``): the design and its cells,
then per metric of :func:`metrics` that some episode measured a figure of the cells' means and intervals and
a table with mean ± the 95 % confidence interval (t distribution) per cell and method, the factor levels as
columns, and a one-way ANOVA across the cells per method; in cells of several humans, then the shift section
(:mod:`.shift_report`). The design and its campaigns are run by
:mod:`fatigue_auction.validation.campaign.experiment`.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from fatigue_auction.validation.campaign.experiment import CELLS, level_label, read_plan

if TYPE_CHECKING:  # the report module loads matplotlib: only when a report is built
    from fatigue_auction.validation.analysis.report import Report

SUMMARY_FILE = "experiment.parquet"
REPORT_STEM = "report"
STAT_COLUMNS = ["method", "metric", "n", "mean", "sd", "ci_low", "ci_high"]
# Summary columns that describe an episode rather than measure it.
NOT_METRICS = {"method", "episode", "seed", "cycles", "sim_minutes", "warmup_s"}
SHIFT_METRICS = (
    ("tasks_per_hour", "throughput: completed tasks/h, whole episode"),
    ("peak_fatigue", "peak fatigue (the most tired human's)"),
    ("pct_time_above_red", "time with a human above the red threshold (%)"),
    ("jain_fatigue", "Jain's fairness index of the humans' mean fatigue"),
    ("mean_queue", "mean pending tasks per cycle"),
    ("human_utilisation_pct", "human utilisation (%)"),
    ("energy_per_robot_task_j", "robot energy per robot task (J)"),
    ("ratio_mean", "mean welfare / optimum of the checked rounds"),
    ("intervention_rate_pct", "shield interventions (% of human proposals)"),
)


def metrics() -> tuple[tuple[str, str], ...]:
    """The metrics the report tables, in order: the campaign report's Table 2 metrics (the study's claims and
    the throughput, whole and steady), then the shift metrics."""
    from fatigue_auction.validation.analysis.report import TABLE_2_METRICS

    table_2 = tuple(TABLE_2_METRICS)
    # A metric in both (tasks/h) is shown once, where Table 2 puts it.
    return table_2 + tuple(m for m in SHIFT_METRICS if m[0] not in {k for k, _ in table_2})


def _cell_episodes(out: Path, cell: Mapping[str, Any]) -> pd.DataFrame:
    from fatigue_auction.validation.campaign.results import read_episodes

    folder = out / cell["dir"]
    return read_episodes(folder) if (folder / "manifest.json").exists() else pd.DataFrame()


def summarise(out: str | Path) -> pd.DataFrame:
    """Per cell, method and metric: n, mean, sd and the 95 % CI of the mean, with the cell's factor levels;
    written to ``OUT/experiment.parquet`` and returned."""
    from fatigue_auction.validation.analysis.stats import describe_table

    out = Path(out)
    plan = read_plan(out)
    keys = [f["key"] for f in plan["factors"]]
    columns = ["cell", *keys, *STAT_COLUMNS]
    frames = []
    for cell in plan["cells"]:
        episodes = _cell_episodes(out, cell)
        if episodes.empty:
            continue
        have = [
            c
            for c in episodes.columns
            if c not in NOT_METRICS
            and not c.startswith("busy_pct_")
            and pd.api.types.is_numeric_dtype(episodes[c])
            and not pd.api.types.is_bool_dtype(episodes[c])
        ]
        methods = [m for m in cell["methods"] if m in set(episodes["method"])]
        d = describe_table(episodes, have, methods)
        d = d.assign(cell=cell["name"], **{k: level_label(cell["levels"][k]) for k in keys})
        frames.append(d[columns])
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=columns)
    frame = frame.astype(
        {
            "cell": str,
            **dict.fromkeys(keys, str),
            "method": str,
            "metric": str,
            "n": int,
            "mean": float,
            "sd": float,
            "ci_low": float,
            "ci_high": float,
        }
    )
    tmp = out / f".{SUMMARY_FILE}.tmp"
    frame.to_parquet(tmp, index=False)
    tmp.replace(out / SUMMARY_FILE)
    return frame


# ------------------------------------------------------------------------------------------ report


def _plus_minus(mean: float, low: float, high: float) -> str:
    from fatigue_auction.validation.analysis.report import plus_minus

    return plus_minus(mean, (high - low) / 2 if math.isfinite(low) and math.isfinite(high) else math.nan)


def _design_blocks(out: Path, plan: Mapping[str, Any], counts: Mapping[str, Mapping[Hashable, int]]) -> list:
    from fatigue_auction.validation.analysis.report import Table, Text, fmt

    keys = [f["key"] for f in plan["factors"]]
    fixed = (
        ", ".join(f"`{k}` = {', '.join(v) if k == 'methods' else level_label(v)}" for k, v in plan["options"].items())
        or "none"
    )
    factors = (
        "; ".join(f"`{f['key']}`: {', '.join(level_label(v) for v in f['levels'])}" for f in plan["factors"])
        or "none (one cell)"
    )
    blocks: list = [
        Text(
            f"Experiment `{plan['name']}` (design file `{Path(plan['design_file']).name}`), scenario "
            f"`{plan['scenario']}`, {plan['episodes']} episodes per cell and method, seed {plan['seed']} (every cell "
            f"runs the same episode seeds: common random numbers). Fixed run options: {fixed}. Factors: {factors}. "
            f"{len(plan['cells'])} cells, each an ordinary campaign in `{CELLS}/<cell>/` (`fatigue-auction report` "
            f"reads it)."
        )
    ]
    rows = []
    for cell in plan["cells"]:
        done = counts.get(cell["name"], {})
        rows.append(
            {
                "cell": cell["name"],
                **{k: level_label(cell["levels"][k]) for k in keys},
                "methods": ", ".join(cell["methods"]),
                "cycles": fmt(cell["options"]["cycles"]) if cell["options"].get("cycles") else "scenario's",
                "finished episodes": ", ".join(f"{m}: {done.get(m, 0)}" for m in cell["methods"]),
            }
        )
    blocks.append(Table("Cells", pd.DataFrame(rows)))
    listed = {c["name"] for c in plan["cells"]}
    stale = sorted(p.name for p in (out / CELLS).glob("*") if p.is_dir() and p.name not in listed)
    if stale:
        blocks.append(
            Text(f"Not in this design (from an earlier one, not compared): {', '.join(f'`{n}`' for n in stale)}.")
        )
    return blocks


def _metric_blocks(
    frame: pd.DataFrame, plan: Mapping[str, Any], episodes: Mapping[str, pd.DataFrame], metric: str, label: str
) -> list:
    from fatigue_auction.validation.analysis import stats
    from fatigue_auction.validation.analysis.report import MIN_COMPLETIONS, Image, Table, Text, fmt, short_rate

    keys = [f["key"] for f in plan["factors"]]
    rows = frame[frame["metric"] == metric]
    if rows.empty:
        return [Text(f"No episode of these cells has `{metric}`.")]
    order = {c["name"]: i for i, c in enumerate(plan["cells"])}
    rows = rows.assign(_order=rows["cell"].map(order)).sort_values(["_order", "method"], kind="stable")
    table = pd.DataFrame(
        {
            **{k: rows[k].tolist() for k in keys},
            "method": rows["method"].tolist(),
            "n": [fmt(int(n)) for n in rows["n"]],
            "mean ± 95 % CI": [
                _plus_minus(m, lo, hi) for m, lo, hi in zip(rows["mean"], rows["ci_low"], rows["ci_high"], strict=True)
            ],
            "95 % CI": [
                ("–" if not (math.isfinite(lo) and math.isfinite(hi)) else f"[{fmt(lo)}, {fmt(hi)}]")
                for lo, hi in zip(rows["ci_low"], rows["ci_high"], strict=True)
            ],
            "sd": [fmt(v) for v in rows["sd"]],
        }
    )
    note = (
        "mean over episodes ± the half-width of the 95 % confidence interval of the mean (t distribution); "
        "no interval with one episode."
    )
    from fatigue_auction.validation.analysis import figures

    picture = figures.png(figures.cell_means(rows[["cell", "method", "mean", "ci_low", "ci_high"]], metric))
    blocks: list = [
        Image(
            f"experiment_{metric}",
            f"{label} per cell and method: mean over episodes and its 95 % confidence interval.",
            picture,
        ),
        Table("Per cell and method", table, note=note),
    ]
    methods = list(dict.fromkeys(rows["method"]))
    if len(plan["cells"]) > 1:
        tests = []
        for method in methods:
            groups = {
                c["name"]: episodes[c["name"]].loc[episodes[c["name"]]["method"] == method, metric]
                for c in plan["cells"]
                if c["name"] in episodes and metric in episodes[c["name"]]
            }
            a = stats.anova(groups)
            if math.isfinite(a.f):
                tests.append(
                    f"{method}: F({a.df_between}, {a.df_within}) = {fmt(a.f)}, p = {stats.format_p(a.p)}, "
                    f"η² = {fmt(a.eta_sq_partial)}"
                )
        if tests:
            blocks.append(Text("One-way ANOVA across the cells, per method: " + "; ".join(tests) + "."))
    found = {name: r for name, ep in episodes.items() if (r := short_rate(ep, metric)) is not None}
    if found:
        what = next(iter(found.values())).what
        cells = ", ".join(f"`{name}` ({r.short} of {r.total})" for name, r in found.items())
        blocks.append(
            Text(
                f"Warning: episodes completing fewer than {MIN_COMPLETIONS} {what} are too short "
                f"for this rate to resolve, in cells {cells}; run longer episodes."
            )
        )
    return blocks


def _same_in_every_cell(out: Path, plan: Mapping[str, Any], episodes: Mapping[str, pd.DataFrame]) -> dict[str, str]:
    """The metrics equal to another by construction in the scenario of every cell that has episodes (a factor
    may change the workflow), each with the metric it equals (``metrics.same_by_construction``)."""
    from fatigue_auction.validation.analysis.metrics import same_by_construction
    from fatigue_auction.validation.campaign.results import read_manifest

    found = [
        same_by_construction(read_manifest(out / c["dir"]).get("scenario", {}))
        for c in plan["cells"]
        if c["name"] in episodes
    ]
    if not found:
        return {}
    return {k: v for k, v in found[0].items() if all(f.get(k) == v for f in found[1:])}


def build_experiment_report(out: str | Path) -> Report:
    """The experiment report of ``out``: the design and its cells, one section per measured metric, then the
    shift section when the cells have several humans (:mod:`.shift_report`)."""
    from fatigue_auction.validation.analysis.report import Report, Section, Text, same_note

    out = Path(out)
    plan = read_plan(out)
    frame = summarise(out)
    episodes = {c["name"]: ep for c in plan["cells"] if not (ep := _cell_episodes(out, c)).empty}
    counts = {name: ep.groupby("method").size().to_dict() for name, ep in episodes.items()}
    sections = [Section("Experiment", _design_blocks(out, plan, counts))]
    # A metric no episode measured (a column missing, or NaN throughout: the shield's rate without the shield,
    # the ratio with the oracle off) has no section: its tables and figures would be empty.
    measured = set(frame.loc[frame["n"] > 0, "metric"])
    same = _same_in_every_cell(out, plan, episodes)
    shown = []
    for metric, label in metrics():
        if metric in same:  # the section of the metric it equals says it all
            continue
        if metric in measured:
            shown.append(metric)
            sections.append(Section(label, _metric_blocks(frame, plan, episodes, metric, label)))
    from fatigue_auction.validation.analysis.shift_report import shift_section

    shift = shift_section(out, plan, frame, episodes)
    if shift is not None:
        sections.append(shift)
    others = sorted(measured - set(shown) - set(same))
    unmeasured = sorted({m for m, _ in metrics()} - measured - set(same))
    notes = []
    if others:
        notes.append(f"`{SUMMARY_FILE}` also holds, per cell and method: {', '.join(f'`{m}`' for m in others)}.")
    if unmeasured and episodes:
        notes.append(f"Not measured by any episode here (no section): {', '.join(f'`{m}`' for m in unmeasured)}.")
    if same:
        notes.append(same_note(same))
    if notes:
        sections.append(Section("Other metrics", [Text(" ".join(notes))]))
    if not episodes:
        sections[0].blocks.append(Text("No cell has finished episodes yet."))
    return Report(f"fatigue-auction experiment: {plan['name']}", sections)


def write_experiment_report(out: str | Path) -> list[Path]:
    """Write ``OUT/report.html`` and ``OUT/report.md``; returns the files written."""
    from fatigue_auction.validation.analysis.report import write_html, write_markdown

    out = Path(out)
    report = build_experiment_report(out)
    return [write_html(report, out / f"{REPORT_STEM}.html"), write_markdown(report, out / f"{REPORT_STEM}.md")]


def cell_table(out: str | Path, metric: str, columns: Sequence[str] = ("mean",)) -> pd.DataFrame:
    """From ``experiment.parquet``: one row per cell and method with the factor levels and ``columns`` of
    ``metric`` (for scripts and notebooks)."""
    out = Path(out)
    path = out / SUMMARY_FILE
    frame = pd.read_parquet(path) if path.exists() else summarise(out)
    keys = [f["key"] for f in read_plan(out)["factors"]]
    rows = frame[frame["metric"] == metric]
    return rows[["cell", *keys, "method", *columns]].reset_index(drop=True)
