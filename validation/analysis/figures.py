"""The report's figures (the study's figures 8-12, from logged data): each function takes DataFrames read from
a results directory and returns a matplotlib Figure; :func:`png` turns one into PNG bytes.

The Agg backend is selected on import, so figures render without a display.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

MOVING_AVERAGE = 100  # cycles in the moving averages of the over-cycles figures
SLOPE_CYCLES = 1000  # the study fits the fatigue slope over the first 1000 cycles
BUDGET_MS = 100.0  # one master cycle at 10 Hz: the hard budget of an auction round
CLAIM_MS = 1.0  # the study's claimed allocation time
GREEDY_BOUND = 1 - 1 / math.e  # the study's claimed approximation ratio
CYCLE_CLASS_EVENTS = {2: ("separation violation", "tab:orange", "o"), 3: ("collision", "tab:red", "x")}
DPI = 110
MAX_POINTS = 20_000  # per method in a scatter or ECDF: beyond this a seeded sample / quantile grid is drawn
# One colour per method across every figure; the study's methods first, others take the next free colours.
_COLOUR_ORDER = ["baseline", "paper", "los", "local_search", "exact"]


def colour(method: str) -> str:
    if method not in _COLOUR_ORDER:
        _COLOUR_ORDER.append(method)
    return f"C{_COLOUR_ORDER.index(method) % 10}"


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes; the figure is closed (figures are made once, embedded once)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def moving_average(x: np.ndarray, window: int = MOVING_AVERAGE) -> np.ndarray:
    """Trailing moving average over up to ``window`` values (shorter at the start, never NaN-padded)."""
    x = np.asarray(x, float)
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(1, x.size + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def per_cycle_mean(cycles: pd.DataFrame, column: str) -> pd.DataFrame:
    """Mean of ``column`` over episodes, per method and cycle: columns ``method``, ``cycle``, ``value``."""
    frame = cycles.groupby(["method", "cycle"], observed=True)[column].mean().rename("value").reset_index()
    return frame.sort_values(["method", "cycle"])


def fatigue_slope(cycle: np.ndarray, value: np.ndarray, head: int = SLOPE_CYCLES) -> tuple[float, float]:
    """Least-squares ``(slope per cycle, intercept)`` over the first ``head`` cycles."""
    keep = (cycle < cycle.min() + head) & np.isfinite(value)
    if keep.sum() < 2:
        return math.nan, math.nan
    fit = stats.linregress(cycle[keep], value[keep])
    return float(fit.slope), float(fit.intercept)


def fatigue_over_cycles(cycles: pd.DataFrame) -> Figure:
    """Figure 8: mean fatigue over cycles per method, its 100-cycle moving average and the slope fitted over
    the first 1000 cycles (the line drawn over the fitted range)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for method, g in per_cycle_mean(cycles, "fatigue").groupby("method"):
        col = colour(str(method))
        c, v = g["cycle"].to_numpy(), g["value"].to_numpy()
        ax.plot(c, v, color=col, alpha=0.25, lw=0.7)
        ax.plot(c, moving_average(v), color=col, lw=1.8, label=f"{method} ({MOVING_AVERAGE}-cycle mean)")
        slope, intercept = fatigue_slope(c, v)
        if math.isfinite(slope):
            head = c[c < c.min() + SLOPE_CYCLES]
            ax.plot(
                head,
                intercept + slope * head,
                color=col,
                ls="--",
                lw=1.2,
                label=f"{method} slope {slope:.3g}/cycle (first {SLOPE_CYCLES})",
            )
    ax.set(xlabel="cycle", ylabel="fatigue (mean over episodes)", title="Human fatigue over auction cycles")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return fig


def utilisation_over_cycles(cycles: pd.DataFrame) -> Figure:
    """Figure 9: share of episodes whose robot is active at each cycle, with its 100-cycle moving average."""
    frame = cycles.assign(robot_active=cycles["robot_active"].astype(float) * 100.0)
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for method, g in per_cycle_mean(frame, "robot_active").groupby("method"):
        ax.plot(
            g["cycle"],
            moving_average(g["value"].to_numpy()),
            color=colour(str(method)),
            lw=1.6,
            label=f"{method} (mean {g['value'].mean():.1f} %)",
        )
    ax.set(
        xlabel="cycle",
        ylabel=f"robot active (%, {MOVING_AVERAGE}-cycle mean)",
        ylim=(0, 100),
        title="Robot utilisation over cycles",
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def safety_events(cycles: pd.DataFrame, methods: Sequence[str]) -> Figure:
    """Figure 10: every separation-violation and collision cycle, by episode (y) and cycle (x), per method."""
    events = cycles[cycles["cycle_class"].isin(list(CYCLE_CLASS_EVENTS))]
    fig, axes = plt.subplots(len(methods), 1, figsize=(8, 1.2 + 1.6 * len(methods)), sharex=True, squeeze=False)
    for ax, method in zip(axes[:, 0], methods, strict=True):
        mine = events[events["method"] == method]
        for klass, (label, colour, marker) in CYCLE_CLASS_EVENTS.items():
            e = mine[mine["cycle_class"] == klass]
            ax.scatter(e["cycle"], e["episode"], s=10, c=colour, marker=marker, label=f"{label} ({len(e)})")
        ax.set_ylabel(f"{method}\nepisode")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("cycle")
    axes[0, 0].set_title("Separation violations and collisions by episode and cycle")
    axes[-1, 0].set_xlim(0, max(1, int(cycles["cycle"].max()) if len(cycles) else 1))
    return fig


def episode_boxplots(episodes: pd.DataFrame, metrics: Sequence[tuple[str, str]], methods: Sequence[str]) -> Figure:
    """Figure 11: per-episode box plots of ``(column, label)`` metrics, one panel each, methods side by side."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.1 * len(metrics), 3.8), squeeze=False)
    for ax, (column, label) in zip(axes[0], metrics, strict=True):
        data = [episodes.loc[episodes["method"] == m, column].dropna().to_numpy(float) for m in methods]
        ax.boxplot(data, tick_labels=list(methods), showmeans=True)
        ax.set_title(label, fontsize=9)
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Per-episode distributions")
    fig.tight_layout()
    return fig


def ratio_distribution(ratios: pd.DataFrame) -> Figure:
    """Figure 12: histogram and ECDF of ``ratio`` (welfare / optimum) per ``method``, with 1 - 1/e marked."""
    fig, (hist, ecdf) = plt.subplots(1, 2, figsize=(10, 3.8))
    finite = ratios[np.isfinite(ratios["ratio"])]
    lo = min(GREEDY_BOUND, float(finite["ratio"].min())) if len(finite) else GREEDY_BOUND
    bins = np.linspace(lo - 0.01, 1.0 + 1e-9, 41)
    for method, g in finite.groupby("method"):
        x = np.sort(g["ratio"].to_numpy(float))
        hist.hist(x, bins=bins, alpha=0.5, color=colour(method), label=f"{method} (n={x.size})")
        share = np.arange(1, x.size + 1) / x.size
        if x.size > MAX_POINTS:  # the ECDF at MAX_POINTS evenly spaced shares: the same curve at screen resolution
            share = np.linspace(0, 1, MAX_POINTS + 1)[1:]
            x = np.quantile(x, share, method="inverted_cdf")
        ecdf.step(x, share, where="post", color=colour(method), label=method)
    for ax in (hist, ecdf):
        ax.axvline(GREEDY_BOUND, color="k", ls=":", lw=1, label="1 - 1/e")
        ax.set_xlabel("welfare / optimum per round")
        ax.grid(alpha=0.3)
    hist.set(ylabel="rounds", yscale="log", title="Optimality ratio")
    ecdf.set(ylabel="share of rounds <= x", title="ECDF")
    hist.legend(fontsize=7)
    ecdf.legend(fontsize=7)
    fig.tight_layout()
    return fig


def ratio_vs_size(ratios: pd.DataFrame) -> Figure:
    """Optimality ratio per round against the instance's number of bids and of tasks (at most
    :data:`MAX_POINTS` rounds per method, a seeded sample beyond)."""
    finite = ratios[np.isfinite(ratios["ratio"])]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, size in zip(axes, ("n_bids", "n_tasks"), strict=True):
        for method, rounds in finite.groupby("method"):
            rng = np.random.default_rng(0)  # seeded: the same results draw the same figure
            g = rounds
            if len(g) > MAX_POINTS:
                g = g.iloc[np.sort(rng.choice(len(g), MAX_POINTS, replace=False))]
            jitter = (rng.random(len(g)) - 0.5) * 0.3  # sizes are integers: spread the points a little
            ax.scatter(g[size] + jitter, g["ratio"], s=6, alpha=0.4, color=colour(method), label=method)
        ax.axhline(GREEDY_BOUND, color="k", ls=":", lw=1)
        ax.set(xlabel=f"{size} of the round's instance")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("welfare / optimum")
    axes[0].legend(fontsize=7)
    fig.suptitle("Optimality ratio against instance size")
    fig.tight_layout()
    return fig


def latency_distributions(timings: pd.DataFrame) -> Figure:
    """Allocator and oracle latency per round (log scale, ms) against the 100 ms budget and the 1 ms claim."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, column, title in zip(axes, ("allocator_us", "oracle_us"), ("allocator", "oracle (exact)"), strict=True):
        ms = timings[column].to_numpy(float) / 1e3 if column in timings else np.array([])
        ms = ms[np.isfinite(ms) & (ms > 0)]
        if ms.size:
            lo, hi = min(ms.min(), CLAIM_MS) / 1.5, max(ms.max(), BUDGET_MS) * 1.5
            bins = np.logspace(math.log10(lo), math.log10(hi), 50)
            for method, g in timings.groupby("method"):
                x = g[column].to_numpy(float) / 1e3
                x = x[np.isfinite(x) & (x > 0)]
                if x.size:
                    ax.hist(x, bins=bins, alpha=0.5, color=colour(str(method)), label=f"{method} (n={x.size})")
        ax.axvline(CLAIM_MS, color="tab:green", ls=":", label="study's claim 1 ms")
        ax.axvline(BUDGET_MS, color="tab:red", ls="--", label="cycle budget 100 ms")
        ax.set(xscale="log", xlabel="ms per round", title=title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("rounds")
    fig.suptitle("Latency per auction round")
    fig.tight_layout()
    return fig


def sensitivity_curve(frame: pd.DataFrame, param: str, metric: str) -> Figure:
    """A sensitivity curve: ``frame`` has columns ``value`` (the parameter's setting), ``mean`` and ``sd`` of
    ``metric`` over runs, and optionally ``method`` (one curve each); the band is +-1 sd."""
    fig, ax = plt.subplots(figsize=(6, 3.8))
    groups = frame.groupby("method") if "method" in frame else [(metric, frame)]
    for label, curve in groups:
        g = curve.sort_values("value")
        x, m, s = (g[c].to_numpy(float) for c in ("value", "mean", "sd"))
        col = colour(str(label))
        ax.plot(x, m, marker="o", color=col, label=str(label))
        ax.fill_between(x, m - s, m + s, color=col, alpha=0.2)
    ax.set(xlabel=param, ylabel=f"{metric} (mean +- 1 sd)", title=f"Sensitivity of {metric} to {param}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def cell_means(frame: pd.DataFrame, metric: str) -> Figure:
    """An experiment's cells compared on one metric: ``frame`` has columns ``cell`` (in the order to show),
    ``method``, ``mean``, ``ci_low`` and ``ci_high``; one point per cell and method with its 95 % CI as an
    error bar (none where the CI is undefined), the methods side by side within a cell."""
    cells = list(dict.fromkeys(frame["cell"]))
    methods = list(dict.fromkeys(frame["method"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(cells) + 2), 4.2))
    width = 0.6 / max(len(methods), 1)
    for j, method in enumerate(methods):
        g = frame[frame["method"] == method].set_index("cell").reindex(cells)
        x = np.arange(len(cells)) + (j - (len(methods) - 1) / 2) * width
        m, lo, hi = (g[c].to_numpy(float) for c in ("mean", "ci_low", "ci_high"))
        err = np.vstack([np.where(np.isfinite(lo), m - lo, 0.0), np.where(np.isfinite(hi), hi - m, 0.0)])
        ax.errorbar(x, m, yerr=err, fmt="o", capsize=3, color=colour(method), label=method)
    ax.set_xticks(np.arange(len(cells)), cells, rotation=30, ha="right", fontsize=7)
    ax.set(ylabel=f"{metric} (mean, 95 % CI)", title=f"{metric} per cell")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def fatigue_traces(traces: Mapping[str, tuple[np.ndarray, Mapping[str, np.ndarray]]], threshold: float) -> Figure:
    """Each human's fatigue over one shift, one panel per method (side by side, the same y axis): ``traces``
    maps a method to the hours of the points and a human's name to the values at them; the threshold is drawn
    as a horizontal line."""
    fig, axes = plt.subplots(1, len(traces), figsize=(5.2 * len(traces), 3.6), sharey=True, squeeze=False)
    for ax, (method, (hours, humans)) in zip(axes[0], traces.items(), strict=True):
        for i, (name, values) in enumerate(humans.items()):
            ax.plot(hours, values, lw=0.8, color=f"C{i}", label=name)
        ax.axhline(threshold, color="tab:red", ls="--", lw=1, label=f"threshold {threshold:g}")
        ax.set(xlabel="hours into the shift", title=method)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("fatigue")
    fig.tight_layout()
    return fig


def throughput_vs_peak(points: pd.DataFrame, thresholds: Sequence[float]) -> Figure:
    """Throughput against peak fatigue: one point per row of ``points`` (columns ``label``, ``base``,
    ``shielded``, and ``mean``/``ci_low``/``ci_high`` of ``x`` and ``y`` as ``x_mean``, ``x_ci_low``, ...)
    with its 95 % CI both ways (none where undefined); a base method keeps its colour with and without the
    shield, the shielded ones a square marker; each threshold a vertical line."""
    fig, ax = plt.subplots(figsize=(6.8, 4.4))

    def err(row: pd.Series, axis: str) -> list[list[float]]:
        m, lo, hi = (float(row[f"{axis}_{c}"]) for c in ("mean", "ci_low", "ci_high"))
        return [[m - lo if math.isfinite(lo) else 0.0], [hi - m if math.isfinite(hi) else 0.0]]

    for _, row in points.iterrows():
        ax.errorbar(
            row["x_mean"],
            row["y_mean"],
            xerr=err(row, "x"),
            yerr=err(row, "y"),
            capsize=3,
            fmt="s" if row["shielded"] else "o",
            color=colour(row["base"]),
            mfc="none" if row["shielded"] else None,
        )
        ax.annotate(row["label"], (row["x_mean"], row["y_mean"]), fontsize=6, xytext=(4, 3), textcoords="offset points")
    for t in thresholds:
        ax.axvline(t, color="tab:red", ls="--", lw=1)
    handles = [plt.Line2D([], [], color=colour(b), marker="o", ls="") for b in dict.fromkeys(points["base"])]
    labels = list(dict.fromkeys(points["base"]))
    if points["shielded"].any():
        handles.append(plt.Line2D([], [], color="0.4", marker="s", mfc="none", ls=""))
        labels.append("with the shield")
    handles.append(plt.Line2D([], [], color="tab:red", ls="--"))
    labels.append("threshold")
    ax.legend(handles, labels, fontsize=7)
    ax.set(
        xlabel="peak fatigue (mean over episodes, 95 % CI)",
        ylabel="tasks/h (mean over episodes, 95 % CI)",
        title="Throughput against peak fatigue",
    )
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def round_sizes(rounds: pd.DataFrame) -> Figure:
    """Histogram of the tasks per auction round (``rounds``: columns ``method``, ``n_tasks``), per method."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    top = int(rounds["n_tasks"].max()) if len(rounds) else 1
    bins: int | list[float] = np.arange(0.5, top + 1.5).tolist() if top <= 60 else 60
    for method, g in rounds.groupby("method", sort=False):
        ax.hist(g["n_tasks"], bins=bins, alpha=0.5, color=colour(str(method)), label=f"{method} (n={len(g)})")
    ax.set(xlabel="tasks in the round", ylabel="rounds", title="Tasks per auction round")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
