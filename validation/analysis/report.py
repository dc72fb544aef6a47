"""The campaign report, built from a results directory alone (README "Results layout").

:func:`build_report` reads the tables and returns a :class:`Report`: sections of text, tables (already
formatted as strings), figures (PNG bytes) and attachments (the worst auction rounds as CATS files).
:func:`write_html` renders it self-contained (figures embedded as base64 PNG), :func:`write_markdown` as a
Markdown twin whose figures and attachments go to a ``<stem>_files/`` folder beside it.

A table or column the results do not have is reported as absent, never an error; an episode file that is
missing or damaged is skipped by the readers and listed in the report.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import warnings
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike

from fatigue_auction.twin.semaphore import COLOURS as SEMAPHORE_COLOURS
from fatigue_auction.validation.analysis import figures, stats
from fatigue_auction.validation.analysis.metrics import same_by_construction
from fatigue_auction.validation.analysis.study import CLAIMS, table_2
from fatigue_auction.validation.campaign.compact import COMPACT, TRACE_STEP_S
from fatigue_auction.validation.campaign.results import (
    PART_FILE,
    ResultsWarning,
    list_tables,
    read_episodes,
    read_failures,
    read_manifest,
    read_table,
    results_form,
    summary_path,
    table_path,
)

# Table 2 of the report: the study's four claims first, then the real throughput and separation compliance.
TABLE_2_METRICS = (
    ("active_cycles_per_min", "throughput: robot-active cycles/min (the study's measure, = 60 f × robot utilisation)"),
    ("tasks_per_hour", "throughput: completed tasks/h, whole episode"),
    ("tasks_per_hour_steady", "throughput: completed tasks/h, steady state (after the warm-up)"),
    ("products_per_hour", "throughput: completed products/h, whole episode"),
    ("products_per_hour_steady", "throughput: completed products/h, steady state (after the warm-up)"),
    ("mean_fatigue", "mean fatigue per cycle"),
    ("robot_utilisation_pct", "robot utilisation (%)"),
    ("collision_free_pct", "collision-free cycles (%): no unintended contact, no partner contact above the PFL cap"),
    ("intended_contact_pct", "intended-contact cycles (%): joint partners in contact under PFL, at or below the cap"),
    ("contacts_above_pfl", "joint partners' contact cycles above the PFL cap (collisions)"),
    ("separation_compliance_pct", "separation-compliant cycles (%)"),
)
BOXPLOT_METRICS = (
    ("active_cycles_per_min", "active cycles/min"),
    ("tasks_per_hour_steady", "tasks/h (steady)"),
    ("products_per_hour_steady", "products/h (steady)"),
    ("mean_fatigue", "mean fatigue"),
)
# A throughput and the completions it counts: an episode with fewer than MIN_COMPLETIONS of them is too short
# for the rate to resolve (one completion more or less moves it by 5 % or more).
COMPLETIONS = {
    "tasks_per_hour": ("tasks_done", "tasks"),
    "tasks_per_hour_steady": ("tasks_done_steady", "tasks"),
    "products_per_hour": ("products_done", "products"),
    "products_per_hour_steady": ("products_done_steady", "products"),
}
MIN_COMPLETIONS = 20
IDENTITY_RTOL = 1e-9
CYCLE_COLUMNS = ("cycle", "fatigue", "robot_active", "cycle_class")
ROUND_COLUMNS = (
    "cycle",
    "n_tasks",
    "n_bids",
    "welfare",
    "value_paper",
    "value_los",
    "value_local_search",
    "optimum",
    "ratio",
    "lp_bound",
    "status",
)
INSTANCE_COLUMNS = ("bid_agent", "bid_ptr", "bid_tasks", "bid_values", "bid_durations", "capacities", "n_tasks")
GREEDY_VALUES = {
    "value_paper": "paper greedy (b/|S|)",
    "value_los": "LOS greedy (b/√|S|)",
    "value_local_search": "greedy + local search",
}
# The task value is the same for every agent bidding on the same tasks at the same time, so winners are
# separated by their costs and a bundle's synergy: these are the terms that can decide a winner.
DECIDING_TERMS = ("time", "energy", "proximity", "fatigue", "complexity", "synergy")
ROLES = ("material_delivery", "tray_loading", "part_transfer", "hmi_supervision", "quality_inspection", "packaging")
WORST_ROUNDS = 10
DECISION_ROUNDS_PER_METHOD = 3
SEED_ROWS = 20  # episodes listed with their seed; the full list stays in manifest.json
ASSETS = "\x00assets\x00"  # stands for the attachment folder's name until a writer knows it


# ------------------------------------------------------------------------------------------ the document


@dataclass(frozen=True)
class Text:
    text: str


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Table:
    title: str
    frame: pd.DataFrame  # every cell already a string
    note: str = ""


@dataclass(frozen=True)
class Image:
    name: str  # file stem in the Markdown twin's folder
    caption: str
    png: bytes


@dataclass
class Section:
    title: str
    blocks: list[Text | Code | Table | Image] = field(default_factory=list)


@dataclass
class Report:
    title: str
    sections: list[Section]
    attachments: dict[str, str] = field(default_factory=dict)  # file name -> text

    def section(self, title: str) -> Section:
        return next(s for s in self.sections if s.title == title)


# ------------------------------------------------------------------------------------------ formatting


def fmt(x: Any) -> str:
    """One table cell: 4 significant digits, scientific outside [1e-3, 1e5), "-" for a missing number."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        if x == 0:
            return "0"  # also -0.0
        if not 1e-3 <= abs(x) < 1e5:
            return f"{x:.3e}"
        return f"{x:.4g}"
    return str(x)


SIGNIFICANT = 4  # the significant digits fmt prints


def plus_minus(mean: float, spread: float) -> str:
    """``mean ± spread`` (an sd, or a confidence interval's half-width) as every table and the terminal print it.

    The mean through :func:`fmt` (four significant digits); the spread rounded to the decimal place of the mean's
    fourth significant digit, so that both are given to the same precision and the spread shows no digit the
    mean does not (``0.2486 ± 0.0063``, ``219.6 ± 32.2``, ``0.196 ± 0.0004``). A spread that rounds to nothing
    there cannot be told apart from the mean's own rounding and prints as 0: the floating-point noise of
    identical values (``43.2 ± 7.3e-15`` is ``43.2 ± 0``), or a spread too small to show at this precision.
    With a mean of exactly 0 the spread is printed by :func:`fmt`. The mean alone when the spread is not finite;
    "–" for a missing mean."""
    if not math.isfinite(mean):
        return fmt(mean) if math.isinf(mean) else "–"
    if not math.isfinite(spread):
        return fmt(mean)
    if mean == 0:
        return f"{fmt(mean)} ± {fmt(spread)}"
    place = math.floor(math.log10(abs(mean))) - (SIGNIFICANT - 1)  # the mean's last digit is worth 10^place
    rounded = round(spread / 10.0**place) * 10.0**place
    if rounded == 0:
        return f"{fmt(mean)} ± 0"
    digits = max(1, math.floor(math.log10(abs(rounded))) - place + 1)  # the spread's digits down to that place
    return f"{fmt(mean)} ± {rounded:.{digits}g}"


def _ci(low: float, high: float) -> str:
    return "–" if not (math.isfinite(low) and math.isfinite(high)) else f"[{fmt(low)}, {fmt(high)}]"


def _cells(frame: pd.DataFrame, p_columns: Sequence[str] = ("p",)) -> pd.DataFrame:
    out = {}
    for column in frame.columns:
        f = stats.format_p if column in p_columns else fmt
        out[column] = [f(v) for v in frame[column].tolist()]
    return pd.DataFrame(out, columns=list(frame.columns))


# ------------------------------------------------------------------------------------------ reading


class _Results:
    """The results directory as the report sees it: tables read once, absent parts and skipped files noted."""

    def __init__(self, out_dir: Path) -> None:
        self.dir = out_dir
        self.skipped: dict[str, None] = {}  # warning text naming each skipped file, in order
        self.absent: list[str] = []
        self.attachments: dict[str, str] = {}  # file name -> text, written beside the report
        self.manifest = read_manifest(out_dir)
        # Metrics equal to another by construction in this scenario (product -> task rates): shown once.
        self.same = same_by_construction(self.manifest.get("scenario", {}))
        self.episodes = self._collect(read_episodes, out_dir)
        self.failures = read_failures(out_dir)
        self.tables = set(self._collect(list_tables, out_dir))

    def _collect(self, reader: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = reader(*args, **kwargs)
        for w in caught:
            if issubclass(w.category, ResultsWarning):
                self.skipped[str(w.message)] = None
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return value

    def columns_of(self, name: str) -> set[str]:
        """Every column a readable file of table ``name`` of a finished episode has (footers only)."""
        names: set[str] = set()
        for path in sorted((self.dir / name).glob(f"method=*/episode=*/{PART_FILE}")):
            key = (path.parent.parent.name.removeprefix("method="), int(path.parent.name.removeprefix("episode=")))
            if not summary_path(self.dir, key).exists():
                continue  # not committed: the readers ignore it too
            try:
                names.update(pq.read_schema(path).names)
            except (OSError, pa.ArrowException):
                continue  # damaged: read_table names it when the table is read
        return names

    def table(self, name: str, wanted: Sequence[str]) -> pd.DataFrame | None:
        """Table ``name`` with the ``wanted`` columns it has (``None`` when no episode wrote it)."""
        if name not in self.tables:
            self.absent.append(f"table `{name}`")
            return None
        have = self.columns_of(name)
        missing = [c for c in wanted if c not in have]
        self.absent.extend(f"column `{name}.{c}`" for c in missing)
        return self._collect(read_table, self.dir, name, columns=[c for c in wanted if c in have])

    def metrics(self, wanted: Iterable[str]) -> list[str]:
        """The episode-summary columns of ``wanted`` that these results have, less those that repeat another
        by construction (:attr:`same`)."""
        wanted = [m for m in wanted if m not in self.same]
        self.absent.extend(f"column `episodes.{m}`" for m in wanted if m not in self.episodes.columns)
        return [m for m in wanted if m in self.episodes.columns]


def _methods(episodes: pd.DataFrame) -> list[str]:
    """Methods in a stable order: the baseline first, the study's auction second, the rest sorted."""
    found = sorted(episodes["method"].unique()) if len(episodes) else []
    first = [m for m in (stats.BASELINE, stats.CHALLENGER) if m in found]
    return first + [m for m in found if m not in first]


# ------------------------------------------------------------------------------------------ sections


def table_2_section(res: _Results, methods: list[str]) -> Section:
    s = Section("Table 2: the study's claims")
    ep = res.episodes
    metrics = res.metrics(m for m, _ in TABLE_2_METRICS)
    labels = dict(TABLE_2_METRICS)
    study = table_2()
    rows = []
    desc = stats.describe_table(ep, metrics, methods)
    r: Any  # a row of describe_table's columns (pandas-stubs types each field as any scalar)
    for r in desc.itertuples():
        ref = study.get(r.method, {}).get(r.metric)
        rows.append(
            {
                "metric": labels[r.metric],
                "method": r.method,
                "n": fmt(r.n),
                "mean ± sd": plus_minus(r.mean, r.sd),
                "95 % CI": _ci(r.ci_low, r.ci_high),
                "study (mean ± sd)": plus_minus(*ref) if ref else "–",
            }
        )
    s.blocks.append(
        Text(
            f"Mean ± sd over episodes and the 95 % confidence interval of the mean (t distribution). "
            f"The study's values come from its Table 2 (`validation/study.toml`); its "
            f'"{study[stats.CHALLENGER]["label"]}" row is compared with `{stats.CHALLENGER}`, its '
            f'"{study[stats.BASELINE]["label"]}" row with `{stats.BASELINE}`.'
        )
    )
    s.blocks.append(
        Table(
            "Per method",
            pd.DataFrame(rows, columns=["metric", "method", "n", "mean ± sd", "95 % CI", "study (mean ± sd)"]),
        )
    )
    s.blocks.extend(_throughput_notes(res))
    if same := same_note(res.same):
        s.blocks.append(Text(same))
    one_measurement = _identity_holds(res)
    if one_measurement:
        f = float(res.manifest["scenario"]["episode"]["frequency_hz"])
        s.blocks.append(
            Text(
                f"The study's throughput and robot-utilisation claims are one measurement: active "
                f"cycles per minute = 60 f × robot utilisation, which holds for every episode here "
                f"(f = {fmt(f)} Hz, so {fmt(6 * f)} active cycles/min per utilisation point; the "
                f"study's 360 and 300 cycles/min at 10 Hz are 60.0 % and 50.0 %, its own 60.2 % "
                f"and 50.0 % utilisation). Their verdict is given once."
            )
        )
    verdicts = []
    for metric, claim, direction in CLAIMS:
        if metric not in metrics or (one_measurement and metric == "robot_utilisation_pct"):
            continue
        label = claim
        if one_measurement and metric == "active_cycles_per_min":
            label = f"{claim} = 60 f × robot utilisation (%)"
        ref_b = study.get(stats.BASELINE, {}).get(metric)
        ref_p = study.get(stats.CHALLENGER, {}).get(metric)
        study_diff = ref_p[0] - ref_b[0] if ref_b and ref_p else math.nan
        v = stats.verdict(ep, metric, direction, study_diff, methods)
        verdicts.append(
            {
                "claim": label,
                "better when": "higher" if direction > 0 else "lower",
                f"study {stats.CHALLENGER} − {stats.BASELINE}": fmt(study_diff),
                f"measured {stats.CHALLENGER} − {stats.BASELINE}": fmt(v.diff),
                "Tukey 95 % CI": _ci(v.ci_low, v.ci_high),
                "p (Tukey)": stats.format_p(v.p, v.p_floor),
                "verdict": v.verdict,
                "study's difference in CI": "–" if v.study_in_ci is None else fmt(v.study_in_ci),
            }
        )
    s.blocks.append(
        Table(
            "Verdict per claim",
            pd.DataFrame(verdicts),
            note=f"Tukey HSD over all methods in these results. "
            f"confirmed: the difference has the claimed sign and Tukey's p < {stats.ALPHA}; "
            f"opposite: significant with the other sign; not confirmed: not significant; "
            f"not tested: a method is missing.",
        )
    )
    return s


def _throughput_notes(res: _Results) -> list[Text]:
    """What the steady-state throughput leaves out, and a warning per throughput whose episodes completed too
    few tasks or products for the rate to resolve."""
    ep = res.episodes
    blocks = []
    if "warmup_s" in ep.columns and len(ep):
        warm = sorted(set(ep["warmup_s"].round(6)))
        blocks.append(
            Text(
                f"Throughput per hour is shown over the whole episode and in steady state, leaving out "
                f"a warm-up of {', '.join(fmt(w) for w in warm)} s (scenario key `episode.warmup_s`; "
                f'"auto": until the first product\'s flow could have completed). Before it no '
                f"product can be finished, so a short episode's whole-episode rate mostly measures "
                f"the warm-up."
            )
        )
    for metric in COMPLETIONS:
        short = None if metric in res.same else short_rate(ep, metric)
        if short is not None:
            blocks.append(Text(short.warning()))
    return blocks


def same_note(same: Mapping[str, str]) -> str:
    """The sentence that says which metrics are shown once, as the ones they equal by construction ("" if none)."""
    if not same:
        return ""
    pairs = ", ".join(f"`{a}` = `{b}`" for a, b in same.items())
    return (
        f"In this scenario every product is one task (Poisson arrivals: each arrival is a product of its one "
        f"task), so the product counts and rates equal the task ones in every episode by construction ({pairs}); "
        f"each is shown once, under the task metric's name."
    )


@dataclass(frozen=True)
class ShortRate:
    """A throughput some of whose episodes completed fewer than :data:`MIN_COMPLETIONS` of what it counts: too
    few for the rate to resolve. The one rule of the campaign report, the experiment report and the terminal."""

    metric: str
    what: str  # what the rate counts: "tasks" or "products"
    short: int  # episodes below the limit
    total: int
    per_method: dict[str, int]
    fewest: int

    def warning(self) -> str:
        per = ", ".join(f"{m}: {n}" for m, n in self.per_method.items())
        return (
            f"Warning: {self.short} of {self.total} episodes completed fewer than {MIN_COMPLETIONS} {self.what} "
            f"for `{self.metric}` ({per}; fewest {self.fewest}): too short for this rate to resolve; run longer "
            f"episodes (`--cycles`)."
        )


def short_rate(episodes: pd.DataFrame, metric: str) -> ShortRate | None:
    """The :class:`ShortRate` of ``metric`` over ``episodes`` (an episode summary table), or None when it is not a
    throughput, the table lacks its count, or every episode completed enough."""
    if metric not in COMPLETIONS:
        return None
    count, what = COMPLETIONS[metric]
    if metric not in episodes.columns or count not in episodes.columns:
        return None
    short = episodes[episodes[count] < MIN_COMPLETIONS]
    if not len(short):
        return None
    per_method = {str(m): int(n) for m, n in short.groupby("method").size().items()}
    return ShortRate(metric, what, len(short), len(episodes), per_method, int(short[count].min()))


def _identity_holds(res: _Results) -> bool:
    """Whether every episode's active cycles per minute equals 60 f times its robot utilisation (it does with
    one robot; with several, utilisation is per robot and the active cycles count any robot)."""
    ep = res.episodes
    f = res.manifest.get("scenario", {}).get("episode", {}).get("frequency_hz")
    if f is None or not len(ep) or not {"active_cycles_per_min", "robot_utilisation_pct"} <= set(ep.columns):
        return False
    return bool(
        np.allclose(
            ep["active_cycles_per_min"],
            60.0 * float(f) * ep["robot_utilisation_pct"] / 100.0,
            rtol=IDENTITY_RTOL,
            atol=0.0,
        )
    )


def statistics_section(res: _Results, methods: list[str]) -> Section:
    s = Section("Statistics")
    metrics = res.metrics(m for m, _ in TABLE_2_METRICS)
    ep = res.episodes
    s.blocks.append(
        Text(
            f"One-way ANOVA across the methods {', '.join(methods)} (partial eta squared, which "
            f"equals eta squared with one factor), Tukey HSD for every pair (difference a − b with "
            f"its 95 % family-wise interval), and Shapiro-Wilk per metric and method. p-values are "
            f"printed as computed, except a Tukey p at scipy's numerical floor for its test "
            f"(`studentized_range.sf` settles on its integration error, about 1e-15 to 2e-11), "
            f'which is printed as that bound, e.g. "< 2e-12".'
        )
    )
    s.blocks.append(Table("One-way ANOVA", _cells(stats.anova_table(ep, metrics, methods))))
    tukey = stats.tukey_table(ep, metrics, methods)
    cells = _cells(tukey.drop(columns="p_floor"), p_columns=())
    cells["p"] = [stats.format_p(p, floor) for p, floor in zip(tukey["p"], tukey["p_floor"], strict=True)]
    s.blocks.append(Table("Tukey HSD", cells))
    s.blocks.append(
        Table(
            "Shapiro-Wilk",
            _cells(stats.shapiro_table(ep, metrics, methods)),
            note="W and p are undefined below three episodes or for a constant metric.",
        )
    )
    return s


def figures_section(res: _Results, methods: list[str]) -> Section:
    s = Section("Figures")
    compact = results_form(res.manifest) == COMPACT
    cycles = None if compact else res.table("cycles", CYCLE_COLUMNS)
    if compact:
        s.blocks.append(
            Text(
                "Compact results (`--results compact`) keep no per-cycle table: the over-cycles figures are left "
                f"out. Fatigue over time is in the `trace` table, the maximum over every {TRACE_STEP_S:g} s."
            )
        )
    elif cycles is not None and len(cycles):
        have = set(cycles.columns)
        if {"cycle", "fatigue"} <= have:
            s.blocks.append(
                Image(
                    "fatigue_over_cycles",
                    "Fatigue over auction cycles (figure 8 of the study): mean "
                    f"over episodes, {figures.MOVING_AVERAGE}-cycle moving average, slope fitted over "
                    f"the first {figures.SLOPE_CYCLES} cycles.",
                    figures.png(figures.fatigue_over_cycles(cycles)),
                )
            )
        if {"cycle", "robot_active"} <= have:
            s.blocks.append(
                Image(
                    "utilisation_over_cycles",
                    "Robot utilisation over cycles (figure 9).",
                    figures.png(figures.utilisation_over_cycles(cycles)),
                )
            )
        if {"cycle", "cycle_class"} <= have:
            s.blocks.append(
                Image(
                    "safety_events",
                    "Separation violations and collisions by episode and cycle (figure 10).",
                    figures.png(figures.safety_events(cycles, methods)),
                )
            )
    else:
        s.blocks.append(Text("No per-cycle data: the over-cycles figures are left out."))
    present = res.metrics(m for m, _ in BOXPLOT_METRICS)
    box = [(m, label) for m, label in BOXPLOT_METRICS if m in present]
    if box and len(res.episodes):
        s.blocks.append(
            Image(
                "episode_boxplots",
                "Per-episode throughput and fatigue (figure 11).",
                figures.png(figures.episode_boxplots(res.episodes, box, methods)),
            )
        )
    return s


def _share_at_least(x: pd.Series, bound: float) -> float:
    x = x[np.isfinite(x)]
    return float((x >= bound - 1e-12).mean()) if len(x) else math.nan


def _ratio_row(label: str, x: pd.Series) -> dict[str, Any]:
    q = stats.quantile_summary(x)
    return {
        "": label,
        "rounds": int(q["n"]),
        "min": q["min"],
        "p1": q["p1"],
        "p10": q["p10"],
        "median": q["median"],
        "share ≥ 1−1/e": _share_at_least(x, figures.GREEDY_BOUND),
    }


def optimality_section(res: _Results, rounds: pd.DataFrame | None, timings: pd.DataFrame | None) -> Section:
    s = Section("Optimality gap")
    if rounds is None or not len(rounds):
        s.blocks.append(Text("No auction rounds in these results (a baseline-only campaign has none)."))
    else:
        _optimality_tables(s, res, rounds)
    s.blocks.extend(_latency_blocks(timings))
    return s


def _optimality_tables(s: Section, res: _Results, rounds: pd.DataFrame) -> None:
    have = set(rounds.columns)
    if "status" in have:
        counts = rounds.groupby(["method", "status"]).size().rename("rounds").reset_index()
        s.blocks.append(
            Table(
                "Rounds by oracle status",
                _cells(counts),
                note="`unchecked` rounds were not given to the oracle (their optimum is NaN).",
            )
        )
    checked = "ratio" in have and bool(rounds["ratio"].notna().any())
    bounded = "lp_bound" in have and bool((rounds["lp_bound"] > 0).any())
    if not (checked or bounded):  # e.g. --oracle off: tables of empty rows would say nothing
        s.blocks.append(
            Text(
                "No round was checked against the oracle and none has an LP bound (the campaign "
                "ran with `--oracle off`): these results hold no optimality gap."
            )
        )
        return
    if {"ratio"} <= have:
        rows = [_ratio_row(str(m), g["ratio"]) for m, g in rounds.groupby("method")]
        s.blocks.append(
            Text(
                f"The ratio is the allocator's welfare over the exact optimum, per checked round. "
                f"1 − 1/e ≈ {figures.GREEDY_BOUND:.4f} is the study's claimed guarantee; for this "
                f"greedy it is not a theorem (worst case 1/k for bundles of k tasks), so the table "
                f"gives the measured distribution."
            )
        )
        s.blocks.append(Table("Welfare / optimum per round", _cells(pd.DataFrame(rows))))
        finite = rounds[np.isfinite(rounds["ratio"])]
        if len(finite):
            s.blocks.append(
                Image(
                    "ratio_distribution",
                    "Optimality ratio per round: histogram and ECDF.",
                    figures.png(figures.ratio_distribution(finite)),
                )
            )
            if {"n_bids", "n_tasks"} <= have:
                s.blocks.append(
                    Image(
                        "ratio_vs_size",
                        "Optimality ratio against instance size.",
                        figures.png(figures.ratio_vs_size(finite)),
                    )
                )
                by_size = [
                    {"method": m, **_ratio_row(n, g["ratio"])} for (m, n), g in finite.groupby(["method", "n_tasks"])
                ]
                s.blocks.append(
                    Table(
                        "Welfare / optimum by the round's number of tasks",
                        _cells(pd.DataFrame(by_size).rename(columns={"": "n_tasks"})),
                    )
                )
    if {"welfare", "lp_bound"} <= have:
        lp = rounds["lp_bound"].where(rounds["lp_bound"] > 0)
        rows = [_ratio_row(str(m), (g["welfare"] / lp.loc[g.index])) for m, g in rounds.groupby("method")]
        s.blocks.append(
            Table(
                "Certified bound: welfare / LP bound (every round, checked or not)",
                _cells(pd.DataFrame(rows)),
                note="The LP relaxation bounds the optimum from above, so this ratio is a lower "
                "bound on welfare / optimum that needs no exact solve.",
            )
        )
    greedy = [c for c in GREEDY_VALUES if c in have]
    if greedy and "optimum" in have:
        opt = rounds["optimum"].where(rounds["optimum"] > 0)
        rows = [_ratio_row(GREEDY_VALUES[c], rounds[c] / opt) for c in greedy]
        s.blocks.append(
            Table(
                "Every logged greedy against the optimum (all checked rounds, all methods)", _cells(pd.DataFrame(rows))
            )
        )
    if {"ratio", "cycle"} <= have:
        s.blocks.extend(_worst_rounds(res, rounds))


def _worst_rounds(res: _Results, rounds: pd.DataFrame) -> list[Text | Table]:
    finite = rounds[np.isfinite(rounds["ratio"])]
    worst = finite.sort_values(["ratio", "method", "episode", "cycle"]).head(WORST_ROUNDS)
    if worst.empty:
        return []
    if results_form(res.manifest) == COMPACT:  # (its rounds table has no instance columns)
        export, files = "No CATS export: compact results keep no round instances (run with `--results full`).", None
    else:
        export, files = _export_instances(res, worst)
    columns = [
        c
        for c in ("method", "episode", "cycle", "n_tasks", "n_bids", "welfare", "optimum", "ratio")
        if c in worst.columns
    ]
    table = _cells(worst[columns].reset_index(drop=True))
    if files is not None:
        table = table.assign(file=files)
    return [Text(f"The {len(worst)} rounds with the lowest ratio. {export}"), Table("Worst rounds", table)]


def _export_instances(res: _Results, worst: pd.DataFrame) -> tuple[str, list[str] | None]:
    """Each worst round's instance as a CATS attachment: the sentence that says so and the file per round."""
    try:
        from fatigue_auction.allocators.cats import format_cats
        from fatigue_auction.allocators.instance import WDPInstance
    except ImportError as exc:
        return f"No CATS export: it needs `allocators.instance` and `allocators.cats` ({exc}).", None
    files = []
    for r in worst.to_dict("records"):
        name = f"worst_{r['method']}_e{int(r['episode']):05d}_c{int(r['cycle']):06d}.cats"
        comment = (
            f"{r['method']} episode {int(r['episode'])} cycle {int(r['cycle'])}: welfare "
            f"{r.get('welfare')!r}, optimum {r.get('optimum')!r}, ratio {r['ratio']!r}"
        )
        inst = _logged_instance(res, r["method"], int(r["episode"]), int(r["cycle"]), WDPInstance)
        if inst is None:
            files.append("– (instance not readable)")
        else:
            files.append(name)
            res.attachments[name] = format_cats(inst, comment)
    return f"Each round's instance is written as a CATS file in `{ASSETS}/` next to this report.", files


def _logged_instance(res: _Results, method: str, episode: int, cycle: int, instance_type: type) -> Any:
    """The winner-determination instance a round logged (``rounds`` stores it in CSR form); None, with the
    reason among the skipped files, when it cannot be read or rebuilt."""
    path = table_path(res.dir, "rounds", (method, episode))
    try:
        names = set(pq.read_schema(path).names)
        columns = ["cycle", *INSTANCE_COLUMNS, *(["bid_partner"] if "bid_partner" in names else [])]
        rows = pq.read_table(path, columns=columns, filters=[("cycle", "=", cycle)]).to_pylist()
        row = rows[0]
        agent_sets: dict[str, ArrayLike] = {}
        if any(q >= 0 for q in row.get("bid_partner") or ()):  # joint bids: each bid's agents, lead then partner
            lead, partner = row["bid_agent"], row["bid_partner"]
            agent_sets["bid_agent_ptr"] = np.concatenate([[0], np.cumsum([1 + (q >= 0) for q in partner])])
            agent_sets["bid_agents"] = [
                a for a, q in zip(lead, partner, strict=True) for a in ((a, q) if q >= 0 else (a,))
            ]
        return instance_type(
            n_tasks=row["n_tasks"],
            n_agents=len(row["capacities"]),
            bid_agent=row["bid_agent"],
            bid_ptr=row["bid_ptr"],
            bid_tasks=row["bid_tasks"],
            values=row["bid_values"],
            durations=row["bid_durations"],
            capacities=row["capacities"],
            xor_group=np.full(len(row["bid_values"]), -1),
            **agent_sets,
        )
    except (OSError, pa.ArrowException, IndexError, KeyError, ValueError) as exc:
        res.skipped.setdefault(f"{path}: instance of cycle {cycle} not exported ({exc})", None)
        return None


def _latency_blocks(timings: pd.DataFrame | None) -> list[Text | Table | Image]:
    if timings is None or not len(timings):
        return [Text("No per-round timings in these results.")]
    rows = []
    for column, part in (("allocator_us", "allocator"), ("oracle_us", "oracle")):
        if column not in timings:
            continue
        for method, g in timings.groupby("method"):
            ms = g[column].to_numpy(float) / 1e3
            ms = ms[np.isfinite(ms)]
            if not ms.size:
                continue
            rows.append(
                {
                    "part": part,
                    "method": method,
                    "rounds": ms.size,
                    "median ms": np.median(ms),
                    "p95 ms": np.quantile(ms, 0.95),
                    "p99 ms": np.quantile(ms, 0.99),
                    "max ms": ms.max(),
                    f"share > {figures.CLAIM_MS:g} ms": float((ms > figures.CLAIM_MS).mean()),
                    f"share > {figures.BUDGET_MS:g} ms": float((ms > figures.BUDGET_MS).mean()),
                }
            )
    blocks: list[Text | Table | Image] = [
        Text(
            f"Wall-clock time per auction round, measured on the machine that ran the campaign (not reproducible "
            f"by nature): the allocator against the {figures.BUDGET_MS:g} ms cycle budget and the study's "
            f"< {figures.CLAIM_MS:g} ms claim, and the exact oracle that checks it."
        ),
        Table("Latency per round", _cells(pd.DataFrame(rows))),
    ]
    blocks.append(
        Image("latency", "Allocator and oracle latency per round.", figures.png(figures.latency_distributions(timings)))
    )
    return blocks


def deciding_term(row: Mapping[Hashable, float | None]) -> str:
    """The term of largest magnitude among :data:`DECIDING_TERMS` (NaN terms ignored); "none" if all are 0."""
    best, best_value = "none", 0.0
    for term in DECIDING_TERMS:
        key = term if term == "synergy" else f"term_{term}"
        value = row.get(key, math.nan)
        if value is not None and math.isfinite(value) and abs(value) > best_value:
            best, best_value = term, abs(value)
    return best


def decisions_section(res: _Results, methods: list[str]) -> Section:
    s = Section("Why the winners won")
    if results_form(res.manifest) == COMPACT:
        s.blocks.append(
            Text(
                "Compact results (`--results compact`) keep no `decisions` table (one row per winning bid, with "
                "its utility's terms): run with `--results full` to explain the winners."
            )
        )
        return s
    wanted = ("cycle", "agent", "tasks", "bid", "term_value", *(f"term_{t}" for t in DECIDING_TERMS[:-1]), "synergy")
    d = res.table("decisions", wanted)
    if d is None or not len(d):
        s.blocks.append(Text("No winning bids logged."))
        return s
    d = d.assign(deciding=[deciding_term(r) for r in d.to_dict("records")])
    s.blocks.append(
        Text(
            "A task's value is the same for every agent bidding on it at the same moment, so winners "
            "are separated by their costs (robot: time, energy, proximity to the human; human: "
            "predicted fatigue, complexity) and by a bundle's synergy (its bid minus the agent's "
            "single-task bids on the same tasks). The deciding term of a winning bid is the one of "
            "largest magnitude."
        )
    )
    share = (
        d.groupby(["method", "agent"])["deciding"]
        .value_counts(normalize=True)
        .rename("share")
        .reset_index()
        .pivot_table(index=["method", "agent"], columns="deciding", values="share", fill_value=0.0)
        .reset_index()
    )
    share.columns.name = None
    counts = d.groupby(["method", "agent"]).size().rename("winning bids").reset_index()
    share = counts.merge(share, on=["method", "agent"])
    s.blocks.append(Table("Share of winning bids by deciding term", _cells(share)))
    rng = np.random.default_rng(0)  # a fixed sample, so the same results give the same report
    picks: list[tuple[str, int, int]] = []
    for method in methods:
        keys = d.loc[d["method"] == method, ["episode", "cycle"]].drop_duplicates().to_numpy()
        if len(keys):
            chosen = keys[np.sort(rng.choice(len(keys), min(DECISION_ROUNDS_PER_METHOD, len(keys)), replace=False))]
            picks.extend((method, int(e), int(c)) for e, c in chosen)
    if not picks:
        return s
    sample = pd.concat([d[(d["method"] == m) & (d["episode"] == e) & (d["cycle"] == c)] for m, e, c in picks])
    show = [
        c
        for c in ("method", "episode", "cycle", "agent", "tasks", "bid", *wanted[4:], "deciding")
        if c in sample.columns
    ]
    s.blocks.append(
        Table(f"Sampled rounds ({DECISION_ROUNDS_PER_METHOD} per method)", _cells(sample[show].reset_index(drop=True)))
    )
    return s


def role_colours(results_dir: str | Path) -> dict[str, int]:
    """Per human role, the semaphore colour seen most while the human was at that role's station (all
    episodes of the results); roles never visited are absent."""
    try:
        cycles = read_table(results_dir, "cycles", columns=["human_station", "semaphore"])
    except Exception:  # an absent table or column: the snapshots then show green
        return {}
    if cycles.empty or "human_station" not in cycles:
        return {}
    at = cycles[cycles["human_station"].isin(ROLES)]
    return {str(role): int(group["semaphore"].mode().iloc[0]) for role, group in at.groupby("human_station")}


def cell_snapshots(
    render: Callable[[str, int, int, int], np.ndarray],
    roles: Sequence[str] = ROLES,
    semaphore: int | Mapping[str, int] = 0,
    width: int = 480,
    height: int = 360,
) -> Section:
    """One rendered picture of the cell per human role. ``render(role, semaphore, width, height)`` returns
    an RGB array (e.g. ``twin.cell.Cell(...).render``); ``semaphore`` (0 green, 1 orange, 2 red) is one colour
    for every role or a colour per role."""
    import matplotlib.pyplot as plt

    s = Section("The cell")
    for role in roles:
        colour = semaphore if isinstance(semaphore, int) else semaphore.get(role, 0)
        rgb = np.asarray(render(role, colour, width, height))
        if rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
            raise ValueError(f"render({role!r}): expected an RGB(A) image array, got shape {rgb.shape}")
        fig = plt.figure(figsize=(width / figures.DPI, height / figures.DPI))
        fig.figimage(rgb[..., :3] if rgb.dtype == np.uint8 else np.clip(rgb[..., :3], 0, 1))
        s.blocks.append(
            Image(f"cell_{role}", f"{role.replace('_', ' ')}: semaphore {SEMAPHORE_COLOURS[colour]}.", figures.png(fig))
        )
    return s


def portable_command(command: Sequence[str]) -> str:
    """The recorded command line with every absolute path reduced to its last part (the program, ``--out``,
    an FMU's path), so that a report does not name the folders of the machine it was made on."""

    def short(arg: str) -> str:
        key, eq, value = arg.partition("=")
        if eq and key.startswith("-") and os.path.isabs(value):
            return f"{key}={Path(value).name}"
        return Path(arg).name if os.path.isabs(arg) else arg

    return " ".join(short(str(a)) for a in command)


def manifest_section(res: _Results) -> Section:
    s = Section("Run manifest")
    m = res.manifest
    if m.get("command"):
        s.blocks.append(Code(portable_command(m["command"])))

    def pairs(title: str, key: str, value: str, mapping: Mapping[str, Any]) -> Table:
        return Table(title, pd.DataFrame({key: list(mapping), value: [fmt(v) for v in mapping.values()]}))

    s.blocks.append(pairs("Versions", "package", "version", m.get("packages", {})))
    hashes = m.get("fmu_hashes", {})
    s.blocks.append(pairs("FMUs (SHA-256)", "FMU", "sha256", hashes) if hashes else Text("No FMU hashes recorded."))
    advisories = [
        {"FMU": fmu, "finding": f["code"], "clause": f["clause"], "message": f["message"]}
        for fmu, found in m.get("fmu_findings", {}).items()
        for f in found
    ]
    if advisories:
        s.blocks.append(
            Table(
                "FMU findings",
                pd.DataFrame(advisories),
                note="advisory: deviations from the FMI standard that this run does not depend on",
            )
        )
    s.blocks.append(pairs("Options", "option", "value", m.get("options", {})))
    episodes = pd.DataFrame(m.get("episodes", []), columns=["method", "episode", "seed"])
    s.blocks.append(
        Table(
            "Episodes and seeds",
            _cells(episodes.head(SEED_ROWS)),
            note=f"{len(episodes)} episodes in the manifest"
            + (f"; the first {SEED_ROWS} are shown, `manifest.json` lists all." if len(episodes) > SEED_ROWS else "."),
        )
    )
    s.blocks.append(Text("Scenario (merged data):"))
    s.blocks.append(Code(json.dumps(m.get("scenario", {}), indent=1, sort_keys=True, default=str)))
    return s


def problems_section(res: _Results) -> Section | None:
    if not (res.skipped or res.failures):
        return None
    s = Section("Missing or corrupt episode files")
    if res.skipped:
        s.blocks.append(
            Text(
                f"{len(res.skipped)} episode files were missing or damaged and were left out; everything else was used:"
            )
        )
        s.blocks.append(Code("\n".join(res.skipped)))
    if res.failures:
        s.blocks.append(
            Table(
                "Failed episodes (not in these results)",
                pd.DataFrame(
                    [
                        {"method": f.method, "episode": f.episode, "seed": f.seed, "kind": f.kind, "error": f.error}
                        for f in res.failures
                    ]
                ),
            )
        )
    return s


def absent_section(res: _Results) -> Section | None:
    if not res.absent:
        return None
    return Section(
        "Absent data",
        [
            Text(
                "Not in these results, so the parts of the report that need them are "
                "left out: " + ", ".join(dict.fromkeys(res.absent)) + "."
            )
        ],
    )


# ------------------------------------------------------------------------------------------ building


def build_report(
    results_dir: str | Path,
    render: Callable[[str, int, int, int], np.ndarray] | None = None,
    title: str | None = None,
    extra: Sequence[Section] = (),
) -> Report:
    """The report of one results directory; ``render`` (see :func:`cell_snapshots`) adds pictures of the cell,
    ``extra`` sections (e.g. a sensitivity analysis) go before the manifest."""
    res = _Results(Path(results_dir))
    methods = _methods(res.episodes)
    counts = ", ".join(f"{m}: {int((res.episodes['method'] == m).sum())}" for m in methods) or "none"
    # By name only: a report is read on other machines, where this one's absolute path means nothing.
    intro = Section(
        "Results",
        [
            Text(
                f"Results directory `{Path(results_dir).resolve().name}`. Finished episodes "
                f"per method: {counts}. Every number below comes from the logged episodes."
            )
        ],
    )
    sections = [intro]
    if len(res.episodes):
        sections += [table_2_section(res, methods), statistics_section(res, methods)]
    sections.append(figures_section(res, methods))
    rounds = res.table("rounds", ROUND_COLUMNS)
    timings = res.table("round_timings", ("cycle", "allocator_us", "oracle_us"))
    sections.append(optimality_section(res, rounds, timings))
    sections.append(decisions_section(res, methods))
    if render is not None:
        sections.append(cell_snapshots(render, semaphore=role_colours(results_dir)))
    sections.extend(extra)
    sections.append(manifest_section(res))
    absent = absent_section(res)
    if absent is not None:
        sections.append(absent)
    problems = problems_section(res)
    if problems is not None:
        sections.insert(1, problems)
    return Report(title or "fatigue-auction report", sections, res.attachments)


# ------------------------------------------------------------------------------------------ writing


def _assets_dir(path: Path) -> Path:
    return path.with_name(f"{path.stem}_files")


def _write_attachments(report: Report, folder: Path) -> None:
    if report.attachments:
        folder.mkdir(parents=True, exist_ok=True)
        for name, text in report.attachments.items():
            (folder / name).write_text(text)


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.2em;font-size:.85em}th,td{border:1px solid #ccc;padding:.25em .5em;
text-align:right}th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}img{max-width:100%}
pre{background:#f6f6f6;padding:.6em;overflow:auto;font-size:.8em;max-height:30em}figcaption{font-size:.85em;color:#555}
.note{font-size:.8em;color:#555}"""


def render_html(report: Report, assets: str = "") -> str:
    """The report as one self-contained HTML page (figures as base64 data URLs)."""
    esc = html.escape
    parts = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(report.title)}</title>"
        f"<style>{_CSS}</style></head><body><h1>{esc(report.title)}</h1><ul>"
    ]
    parts += [f"<li><a href='#s{i}'>{esc(s.title)}</a></li>" for i, s in enumerate(report.sections)]
    parts.append("</ul>")
    for i, section in enumerate(report.sections):
        parts.append(f"<h2 id='s{i}'>{esc(section.title)}</h2>")
        for b in section.blocks:
            if isinstance(b, Text):
                parts.append(f"<p>{esc(b.text.replace(ASSETS, assets))}</p>")
            elif isinstance(b, Code):
                parts.append(f"<pre>{esc(b.text)}</pre>")
            elif isinstance(b, Table):
                head = "".join(f"<th>{esc(str(c))}</th>" for c in b.frame.columns)
                body = "".join(
                    "<tr>" + "".join(f"<td>{esc(str(v))}</td>" for v in row) + "</tr>"
                    for row in b.frame.itertuples(index=False)
                )
                parts.append(f"<h3>{esc(b.title)}</h3><table><tr>{head}</tr>{body}</table>")
                if b.note:
                    parts.append(f"<p class='note'>{esc(b.note)}</p>")
            else:
                data = base64.b64encode(b.png).decode("ascii")
                parts.append(
                    f"<figure><img alt='{esc(b.name)}' src='data:image/png;base64,{data}'>"
                    f"<figcaption>{esc(b.caption)}</figcaption></figure>"
                )
    parts.append("</body></html>")
    return "\n".join(parts)


def _md_cell(value: Any) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def render_markdown(report: Report, assets: str) -> str:
    """The report as Markdown; images are referenced as ``<assets>/<name>.png``."""
    lines = [f"# {report.title}", ""]
    for section in report.sections:
        lines += [f"## {section.title}", ""]
        for b in section.blocks:
            if isinstance(b, Text):
                lines += [b.text.replace(ASSETS, assets), ""]
            elif isinstance(b, Code):
                lines += ["```", b.text, "```", ""]
            elif isinstance(b, Table):
                lines += [f"**{b.title}**", ""]
                cols = [_md_cell(c) or " " for c in b.frame.columns]
                if cols:
                    lines += ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
                    lines += [
                        "| " + " | ".join(_md_cell(v) for v in row) + " |" for row in b.frame.itertuples(index=False)
                    ]
                if b.frame.empty:
                    lines.append("(no rows)")
                lines.append("")
                if b.note:
                    lines += [f"*{b.note}*", ""]
            else:
                lines += [f"![{b.name}]({assets}/{b.name}.png)", "", f"*{b.caption}*", ""]
    return "\n".join(lines)


def write_html(report: Report, path: str | Path) -> Path:
    """Write the self-contained HTML; attachments (CATS files) go to ``<stem>_files/`` beside it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = _assets_dir(path)
    _write_attachments(report, folder)
    path.write_text(render_html(report, folder.name))
    return path


def write_markdown(report: Report, path: str | Path) -> Path:
    """Write the Markdown twin; its figures and attachments go to ``<stem>_files/`` beside it."""
    path = Path(path)
    folder = _assets_dir(path)
    folder.mkdir(parents=True, exist_ok=True)
    for section in report.sections:
        for b in section.blocks:
            if isinstance(b, Image):
                (folder / f"{b.name}.png").write_bytes(b.png)
    _write_attachments(report, folder)
    path.write_text(render_markdown(report, folder.name))
    return path
