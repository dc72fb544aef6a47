"""The shift section of the experiment report, for experiments whose cells have several humans (their cycles
tables hold ``human<k>_fatigue``; :func:`shift_section` returns None otherwise):

- the fatigue traces of one shift (the first episode of the highest-demand cell, or of the last cell without a
  ``workflow.demand`` factor): each human's fatigue over the shift, a method beside its ``+shield`` twin;
- throughput against peak fatigue: one point per cell and method with the 95 % CIs of both means;
- the shield check: every episode of a shielded method against its cell's threshold;
- round sizes and latency in the highest-demand cell, against the communication step's budget.

The threshold and the step come from the scenario each cell's campaign ran, as its manifest records it
(:func:`~fatigue_auction.validation.campaign.experiment.ran_scenario`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fatigue_auction.validation.analysis.report import Image, Section, Table, Text, fmt
from fatigue_auction.validation.campaign.experiment import level_label

DEMAND = "workflow.demand"
TOLERANCE = 1e-6  # the fatigue columns are float32: a peak within this of the threshold is at it
TRACE_POINTS = 1000  # at most this many points per plotted trace; longer traces are binned by their maximum
SIZE_COLUMNS = ("n_tasks", "n_bids")
LATENCY_COLUMNS = (("allocator_us", "allocator"), ("oracle_us", "oracle"))


@dataclass(frozen=True)
class ShiftCell:
    """A cell of several humans as the section needs it."""

    name: str
    folder: Path
    label: str  # its factor levels, short (the figure's point labels)
    methods: list[str]  # the design's methods that have finished episodes, in the design's order
    episodes: pd.DataFrame  # its episode summaries
    humans: list[str]  # its cycles table's human<k>_fatigue columns
    threshold: float  # the shield's threshold (ShieldConfig.threshold_value of the semaphore's red_min)
    h: float  # the communication step (s): one cycle, the round's latency budget


# ------------------------------------------------------------------------------------------ reading


def _per_cycle_table(folder: Path, key: tuple[str, int]) -> tuple[str, Path]:
    """The table of an episode that holds its fatigue over time, and its file: ``cycles`` (full results) or
    ``trace`` (compact results, ``campaign/compact.py``); ``cycles`` when neither file is there."""
    from fatigue_auction.validation.campaign.results import table_path

    for name in ("cycles", "trace"):
        if table_path(folder, name, key).exists():
            return name, table_path(folder, name, key)
    return "cycles", table_path(folder, "cycles", key)


def _cycles_columns(folder: Path, method: str, episode: int) -> list[str]:
    """The column names of one episode's cycles (or trace) file (its schema only: the file may be a shift long)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_schema(_per_cycle_table(folder, (method, episode))[1]).names
    except (OSError, pa.ArrowException):
        return []


def _first_episode(episodes: pd.DataFrame, method: str) -> int:
    return int(episodes.loc[episodes["method"] == method, "episode"].min())


def shift_cells(out: Path, plan: Mapping[str, Any], episodes: Mapping[str, pd.DataFrame]) -> list[ShiftCell]:
    """The cells with finished episodes whose cycles tables have several humans' fatigue, in design order."""
    from fatigue_auction.twin.episode_config import EpisodeConfig
    from fatigue_auction.twin.semaphore import SemaphoreConfig
    from fatigue_auction.twin.shield import ShieldConfig
    from fatigue_auction.validation.analysis.metrics import human_fatigue_columns
    from fatigue_auction.validation.campaign.experiment import ran_scenario

    cells = []
    for cell in plan["cells"]:
        ep = episodes.get(cell["name"])
        if ep is None or ep.empty:
            continue
        methods = [m for m in cell["methods"] if m in set(ep["method"])]
        folder = out / cell["dir"]
        humans = next(
            (
                each
                for m in methods
                if (each := human_fatigue_columns(_cycles_columns(folder, m, _first_episode(ep, m))))
            ),
            [],
        )
        if not humans:
            continue
        scenario = ran_scenario(out, cell)
        red = scenario.section("semaphore", SemaphoreConfig).red_min
        threshold = scenario.section("shield", ShieldConfig).threshold_value(red)
        h = 1.0 / scenario.section("episode", EpisodeConfig).frequency_hz
        label = ",".join(f"{k.rsplit('.', 1)[-1]}={level_label(v)}" for k, v in cell["levels"].items())
        cells.append(ShiftCell(cell["name"], folder, label or cell["name"], methods, ep, humans, threshold, h))
    return cells


def focus_cell(plan: Mapping[str, Any], cells: Sequence[ShiftCell]) -> ShiftCell:
    """The cell whose shift is shown: the highest ``workflow.demand`` (the first such cell in design order),
    or the last cell when demand is not a factor. The busiest cell is where fatigue and round sizes peak."""
    if DEMAND not in {f["key"] for f in plan["factors"]}:
        return cells[-1]
    demand = {c["name"]: float(c["levels"][DEMAND]) for c in plan["cells"]}
    return max(cells, key=lambda c: demand[c.name])


# ------------------------------------------------------------------------------------------ traces


def downsample_max(values: np.ndarray, every: int) -> np.ndarray:
    """The maximum of each run of ``every`` consecutive values (the last run may be shorter): a plot of the
    result keeps every peak, which a plain stride could step over."""
    x = np.asarray(values, float)
    if every <= 1:
        return x
    pad = (-x.size) % every
    return np.concatenate([x, np.full(pad, -np.inf)]).reshape(-1, every).max(axis=1)


def method_pairs(methods: Sequence[str]) -> list[list[str]]:
    """The methods grouped by base name, each group ``[X, X+shield]`` (either may be missing), in order."""
    from fatigue_auction.twin.shield import split_method

    groups: dict[str, list[str]] = {}
    for method in methods:
        groups.setdefault(split_method(method)[0], []).append(method)
    return [sorted(g, key=lambda m: split_method(m)[1]) for g in groups.values()]


def _trace(cell: ShiftCell, method: str) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """One episode's humans' fatigue (the method's first episode): hours, values per human, the bin width in
    cycles. From compact results the trace is already binned by its maximum; binning it again keeps that."""
    import pyarrow.parquet as pq

    from fatigue_auction.validation.campaign.compact import trace_every

    name, path = _per_cycle_table(cell.folder, (method, _first_episode(cell.episodes, method)))
    table = pq.read_table(path, columns=["t", *cell.humans])
    n = table.num_rows
    every = max(1, math.ceil(n / TRACE_POINTS))
    hours = table.column("t").to_numpy()[::every] / 3600.0
    humans = {c.removesuffix("_fatigue"): downsample_max(table.column(c).to_numpy(), every) for c in cell.humans}
    return hours, humans, every * (trace_every(cell.h) if name == "trace" else 1)


def trace_blocks(cell: ShiftCell) -> list:
    import pyarrow as pa

    from fatigue_auction.validation.analysis import figures

    blocks: list = [
        Text(
            f"Fatigue traces of one shift: cell `{cell.name}`, each method's first episode, each human's fatigue "
            "from the cycles table (compact results: the trace table), the shield's threshold "
            f"{fmt(cell.threshold)} as a dashed line."
        )
    ]
    for pair in method_pairs(cell.methods):
        traces, drawn, every = {}, [], 1
        for method in pair:
            try:
                hours, humans, every = _trace(cell, method)
            except (OSError, pa.ArrowException, KeyError) as exc:  # a damaged file: the rest of the report stands
                blocks.append(Text(f"No trace of `{method}`: its cycles file could not be read ({exc})."))
                continue
            traces[f"{method} (episode {_first_episode(cell.episodes, method)})"] = (hours, humans)
            drawn.append(method)
        if not traces:
            continue
        binned = (
            f" Each point is the maximum over {every} cycles ({fmt(every * cell.h)} s), so every peak is kept."
            if every > 1
            else ""
        )
        blocks.append(
            Image(
                f"shift_traces_{'_'.join(p.replace('+', '_') for p in pair)}",
                f"Each human's fatigue over the shift, {' beside '.join(drawn)}.{binned}",
                figures.png(figures.fatigue_traces(traces, cell.threshold)),
            )
        )
    return blocks


# ------------------------------------------------------------------------------------------ trade-off


def tradeoff_points(frame: pd.DataFrame, cells: Sequence[ShiftCell]) -> pd.DataFrame:
    """Per cell and method: mean and 95 % CI (from ``summarise``'s frame) of peak fatigue (x) and tasks/h (y)."""
    from fatigue_auction.twin.shield import split_method

    rows = []
    for cell in cells:
        mine = frame[frame["cell"] == cell.name].set_index(["method", "metric"])
        for method in cell.methods:
            if (method, "peak_fatigue") not in mine.index or (method, "tasks_per_hour") not in mine.index:
                continue
            base, shielded = split_method(method)
            row: dict[str, Any] = {
                "cell": cell.name,
                "method": method,
                "base": base,
                "shielded": shielded,
                "label": cell.label if len(cells) > 1 else method,
            }
            for axis, metric in (("x", "peak_fatigue"), ("y", "tasks_per_hour")):
                for stat in ("mean", "ci_low", "ci_high"):
                    value: Any = mine.loc[(method, metric), stat]  # one number (pandas-stubs: any scalar)
                    row[f"{axis}_{stat}"] = float(value)
            rows.append(row)
    return pd.DataFrame(rows)


def tradeoff_blocks(frame: pd.DataFrame, cells: Sequence[ShiftCell]) -> list:
    from fatigue_auction.validation.analysis import figures

    points = tradeoff_points(frame, cells)
    if points.empty:
        return [Text("No episode has both peak fatigue and tasks/h: no throughput against peak fatigue.")]
    thresholds = sorted({c.threshold for c in cells})
    return [
        Image(
            "shift_throughput_vs_peak",
            "Throughput against peak fatigue per cell and method: means over episodes with their 95 % "
            "confidence intervals both ways (t distribution; none with one episode); squares with the "
            "shield; the dashed line the threshold.",
            figures.png(figures.throughput_vs_peak(points, thresholds)),
        )
    ]


# ------------------------------------------------------------------------------------------ shield check


def shielded_episodes(cells: Sequence[ShiftCell]) -> pd.DataFrame:
    """Every episode of a shielded method: cell, method, episode, peak, threshold, and whether it stayed at or
    below the threshold (within :data:`TOLERANCE`)."""
    from fatigue_auction.twin.shield import split_method

    frames = []
    for cell in cells:
        ep = cell.episodes[[split_method(m)[1] for m in cell.episodes["method"]]]
        frames.append(
            pd.DataFrame(
                {
                    "cell": cell.name,
                    "method": ep["method"],
                    "episode": ep["episode"],
                    "peak": ep["peak_fatigue"].astype(float),
                    "threshold": cell.threshold,
                }
            )
        )
    out = (
        pd.concat(frames, ignore_index=True)
        if frames
        else pd.DataFrame(columns=["cell", "method", "episode", "peak", "threshold"])
    )
    return out.assign(held=out["peak"] <= out["threshold"] + TOLERANCE)


def shield_blocks(cells: Sequence[ShiftCell]) -> list:
    checked = shielded_episodes(cells)
    if checked.empty:
        return [Text("The shield check: no shielded method ran in this experiment.")]
    thresholds = sorted(set(checked["threshold"]))
    named = (
        f"the threshold {fmt(thresholds[0])}"
        if len(thresholds) == 1
        else f"their cell's threshold ({', '.join(fmt(t) for t in thresholds)})"
    )
    failed = checked[~checked["held"]]
    if failed.empty:
        return [
            Text(
                f"The shield check: all {len(checked)} shielded episodes stayed at or below {named} "
                f"(largest peak {fmt(checked['peak'].max())}; tolerance {TOLERANCE:g}, the fatigue "
                f"columns being float32)."
            )
        ]
    table = pd.DataFrame(
        {
            "cell": failed["cell"],
            "method": failed["method"],
            "episode": [fmt(int(e)) for e in failed["episode"]],
            "peak": [fmt(p) for p in failed["peak"]],
            "threshold": [fmt(t) for t in failed["threshold"]],
        }
    )
    return [
        Text(
            f"The shield check failed: {len(failed)} of {len(checked)} shielded episodes went above {named} "
            f"(largest peak {fmt(failed['peak'].max())}; tolerance {TOLERANCE:g})."
        ),
        Table("Shielded episodes above the threshold", table),
    ]


# ------------------------------------------------------------------------------------------ rounds


def _read(cell: ShiftCell, name: str, columns: Sequence[str]) -> pd.DataFrame:
    """A table of the cell with ``columns``, empty when no episode wrote it (a cell of rule-based methods)."""
    from fatigue_auction.validation.campaign.results import ResultsError, read_table

    try:
        return read_table(cell.folder, name, columns=columns)
    except ResultsError:
        return pd.DataFrame(columns=["method", "episode", *columns])


def round_size_table(rounds: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Per method with rounds: their number and the median, 90th percentile and max of each of
    :data:`SIZE_COLUMNS` (numbers, numpy's percentiles)."""
    rows = []
    for method in methods:
        g = rounds[rounds["method"] == method]
        if g.empty:
            continue
        row: dict[str, Any] = {"method": method, "rounds": len(g)}
        for column in SIZE_COLUMNS:
            x = g[column].to_numpy(float)
            row.update(
                {f"{column} median": np.median(x), f"{column} p90": np.percentile(x, 90), f"{column} max": x.max()}
            )
        rows.append(row)
    return pd.DataFrame(rows)


def latency_table(timings: pd.DataFrame, methods: Sequence[str], budget_ms: float) -> pd.DataFrame:
    """Per method with rounds and part (allocator, oracle): the median, 99th percentile and max in ms of the
    rounds it timed, and the share of them over ``budget_ms`` in % (NaN where it timed none: the oracle off)."""
    rows = []
    for method in methods:
        g = timings[timings["method"] == method]
        if g.empty:
            continue
        for column, part in LATENCY_COLUMNS:
            ms = g[column].to_numpy(float) / 1e3
            ms = ms[np.isfinite(ms)]
            some = ms.size > 0
            rows.append(
                {
                    "method": method,
                    "part": part,
                    "rounds timed": ms.size,
                    "median ms": np.median(ms) if some else math.nan,
                    "p99 ms": np.percentile(ms, 99) if some else math.nan,
                    "max ms": ms.max() if some else math.nan,
                    f"% > {budget_ms:g} ms": 100.0 * float(np.mean(ms > budget_ms)) if some else math.nan,
                }
            )
    return pd.DataFrame(rows)


def coalition_gap_table(rounds: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Per method and kind of round (with a joint bid, a coalition of a human and a robot, or without): the
    rounds the oracle checked, their mean and smallest welfare / optimum, and the share below 1 in %."""
    rows = []
    joint = rounds["bid_partner"].map(lambda p: bool(len(p)) and max(p) >= 0) if len(rounds) else pd.Series(dtype=bool)
    for method in methods:
        for label, mask in (("with joint bids", joint), ("without", ~joint)):
            ratio = rounds.loc[(rounds["method"] == method) & mask, "ratio"].to_numpy(float)
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                rows.append(
                    {
                        "method": method,
                        "rounds": label,
                        "checked": ratio.size,
                        "mean ratio": ratio.mean(),
                        "min ratio": ratio.min(),
                        "% below 1": 100.0 * float(np.mean(ratio < 1.0 - 1e-9)),
                    }
                )
    return pd.DataFrame(rows)


def coalition_blocks(cells: Sequence[ShiftCell]) -> list:
    frames = []
    for cell in cells:
        table = coalition_gap_table(_read(cell, "rounds", ("ratio", "bid_partner")), cell.methods)
        if not table.empty:
            frames.append(table.assign(cell=cell.name)[["cell", *table.columns]])
    if not frames:
        return [Text("Optimality gap of the coalition rounds: no round was checked by the oracle (oracle off).")]
    return [
        Text(
            "Optimality gap of the rounds with joint (coalition) bids, a human and a robot on one task, "
            "against the rounds without, per cell and method (checked rounds only)."
        ),
        Table("Welfare / optimum, rounds with and without joint bids", _formatted(pd.concat(frames))),
    ]


def _formatted(frame: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({c: [fmt(v) for v in frame[c].tolist()] for c in frame.columns}, columns=list(frame.columns))


def round_blocks(cell: ShiftCell) -> list:
    from fatigue_auction.validation.analysis import figures

    rounds = _read(cell, "rounds", SIZE_COLUMNS)
    sizes = round_size_table(rounds, cell.methods)
    if sizes.empty:
        return [Text(f"Round sizes and latency: no method of cell `{cell.name}` ran auction rounds.")]
    budget_ms = 1e3 * cell.h
    latency = latency_table(_read(cell, "round_timings", [c for c, _ in LATENCY_COLUMNS]), cell.methods, budget_ms)
    return [
        Text(
            f"Round sizes and latency at the highest demand (cell `{cell.name}`), per method that ran auction "
            f"rounds. The budget of a round is the communication step, {fmt(budget_ms)} ms (1 / "
            f"episode.frequency_hz); the times are wall-clock, measured on the machine that ran the campaign."
        ),
        Table("Tasks and bids per round", _formatted(sizes), note="median, 90th percentile and max over rounds."),
        Table(
            "Latency per round",
            _formatted(latency),
            note="median, 99th percentile and max over the rounds timed; the share over the budget.",
        ),
        Image(
            "shift_round_sizes",
            f"Tasks per auction round in cell `{cell.name}`, per method.",
            figures.png(figures.round_sizes(rounds[rounds["method"].isin(sizes["method"])])),
        ),
    ]


# ------------------------------------------------------------------------------------------ the section


def shift_section(
    out: Path, plan: Mapping[str, Any], frame: pd.DataFrame, episodes: Mapping[str, pd.DataFrame]
) -> Section | None:
    """The shift section, or None when no cell has several humans (the report is then as without it)."""
    cells = shift_cells(out, plan, episodes)
    if not cells:
        return None
    focus = focus_cell(plan, cells)
    return Section(
        "Shift",
        [
            *trace_blocks(focus),
            *tradeoff_blocks(frame, cells),
            *shield_blocks(cells),
            *round_blocks(focus),
            *coalition_blocks(cells),
        ],
    )
