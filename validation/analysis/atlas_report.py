"""The gap atlas's files: its rows, worst instances, figures and Markdown report (the numbers come from
:mod:`~fatigue_auction.validation.analysis.atlas`'s rows)."""

from __future__ import annotations

import os
import platform
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from fatigue_auction.allocators.cats import write_cats
from fatigue_auction.allocators.lp_greedy import LP_EPS
from fatigue_auction.validation.analysis.atlas import (
    GREEDY_BOUND,
    PUBLISHED_ERROR,
    Atlas,
    cell_summary,
    published_comparison,
)
from fatigue_auction.validation.analysis.figures import colour, plt, png

LABELS = {
    "paper": "paper greedy (b/|S|)",
    "los": "LOS greedy (b/√|S|)",
    "local_search": "greedy + local search",
    "lp_greedy": "LP-guided greedy + local search",
}


def figures(atlas: Atlas, cell: pd.DataFrame | None) -> dict[str, bytes]:
    """``ratio_vs_size.png``: each instance's ratio against its number of bids, one panel per allocator,
    distributions by colour, the co-simulation's rounds in grey; ``median_ratio.png``: the median per cell."""
    rows = atlas.rows
    dists = list(dict.fromkeys(rows["distribution"]))
    names = atlas.allocators
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), sharex=True, sharey=True, squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        if cell is not None and f"ratio_{name}" in cell:
            ax.scatter(
                cell["n_bids"], cell[f"ratio_{name}"], s=6, c="0.6", alpha=0.3, lw=0, label="co-simulation rounds"
            )
        for k, dist in enumerate(dists):
            g = rows[rows["distribution"] == dist]
            jitter = np.exp(np.linspace(-0.08, 0.08, len(g))) if len(g) > 1 else 1.0
            proven = g["certified"].to_numpy()
            x = g["n_bids"].to_numpy() * jitter
            y = g[f"ratio_{name}"].to_numpy()
            ax.scatter(x[proven], y[proven], s=14, color=f"C{k}", label=dist)
            ax.scatter(x[~proven], y[~proven], s=14, facecolors="none", edgecolors=f"C{k}")
        ax.axhline(GREEDY_BOUND, color="k", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("bids in the instance")
        ax.set_title(LABELS.get(name, name), fontsize=10)
        if cell is not None and f"ratio_{name}" not in cell:
            ax.text(0.02, 0.02, "not logged by the co-simulation", transform=ax.transAxes, fontsize=8, color="0.4")
    axes[0][0].set_ylabel("welfare / optimum (hollow: / proven bound)")
    axes[0][0].legend(fontsize=7, loc="lower left")
    out = {"ratio_vs_size.png": png(fig)}

    summary = cell_summary(rows, names)
    fig, axes = plt.subplots(1, len(dists), figsize=(3.6 * len(dists), 3.4), sharey=True, squeeze=False)
    for ax, dist in zip(axes[0], dists, strict=True):
        s = summary[summary["distribution"] == dist]
        for name in names:
            t = s[s["allocator"] == name]
            ax.plot(t["bids"], t["median"], marker="o", color=colour(name), label=LABELS.get(name, name))
            ax.fill_between(t["bids"], t["min"], t["median"], color=colour(name), alpha=0.12)
        ax.axhline(GREEDY_BOUND, color="k", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_title(dist, fontsize=10)
        ax.set_xlabel("bids")
    axes[0][0].set_ylabel("median ratio (band: down to the minimum)")
    axes[0][0].legend(fontsize=7, loc="lower left")
    out["median_ratio.png"] = png(fig)
    return out


def _cell(text: str) -> str:
    return text.replace("|", "\\|")  # a literal bar inside a Markdown table cell


def _f(v: float | np.floating, digits: int = 3) -> str:
    return f"{v:.{digits}f}"


def _ms(v: float) -> str:
    return f"{v:.3f}" if v < 1 else f"{v:.1f}" if v < 1000 else f"{v:,.0f}"


def markdown(
    atlas: Atlas, command: str, machine: str, worst_files: dict, cell: pd.DataFrame | None, cell_source: str
) -> str:
    rows, names = atlas.rows, atlas.allocators
    summary = cell_summary(rows, names)
    n_total = len(rows)
    unproven = rows[~rows["certified"]]
    lines = [
        "# Gap atlas: greedy winner determination against proven optima on the CATS distributions",
        "",
        f"Produced by one command, `{command}`, on {utc_now()}; it ran for **{atlas.seconds / 60:.1f} min** "
        f"({atlas.seconds:.0f} s).",
        f"Machine: {machine} (shared with other jobs while this ran; times are wall clock).",
        f"Grid: {len(set(rows['distribution']))} distributions x {len(atlas.sizes)} sizes "
        f"({', '.join(f'{g}x{b}' for g, b in atlas.sizes)} goods x bids), {atlas.instances} seeded instances per "
        f"cell (seed {atlas.seed}), {n_total} instances; HiGHS time limit {atlas.time_limit:g} s per instance.",
        f"Rows: `gap-atlas.parquet` (one per instance); figures and each cell's worst instance (CATS file) in "
        f"`gap-atlas_files/`. Every instance regenerates with `fatigue-auction gap --generate DIST:GOODSxBIDS "
        f"--instances N --seed {atlas.seed}`.",
        "",
        "Ratio = allocator welfare / optimum. Where HiGHS did not prove optimality within the limit, the ratio is "
        "against min(dual bound, LP bound) - a proven lower bound on the true ratio - and the cell is flagged "
        f"**bound** ({len(unproven)} of {n_total} instances). 1 - 1/e = {GREEDY_BOUND:.3f} is the study's claimed "
        "ratio; it is not a guarantee of b/|S| greedy (worst case 1/k).",
        "",
        "## Ratios per distribution and size",
        "",
        "Median / p10 / minimum of welfare/optimum; `proven` counts instances whose optimum HiGHS proved.",
        "",
        "| distribution | goods x bids | proven | " + " | ".join(_cell(LABELS.get(n, n)) for n in names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for (dist, goods, bids), s in summary.groupby(["distribution", "goods", "bids"], sort=False):
        proven = int(s["proven"].iloc[0])
        count = int(s["instances"].iloc[0])
        flag = "" if proven == count else " **bound**"
        cells = [f"{_f(r['median'])} / {_f(r['p10'])} / {_f(r['min'])}" for _, r in s.iterrows()]
        lines.append(f"| {dist} | {goods}x{bids} | {proven}/{count}{flag} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Share at or above 1 - 1/e, time per allocation, oracle",
        "",
        "Share of instances with ratio >= 1 - 1/e; median milliseconds per allocation (one call each); the "
        "oracle's median time (build, warm start, proof or time limit) and status counts.",
        "",
        "| distribution | goods x bids | "
        + " | ".join(f"{n} share" for n in names)
        + " | "
        + " | ".join(f"{n} ms" for n in names)
        + " | oracle ms | optimal / time limit |",
        "|---|---|" + "---|" * (2 * len(names) + 2),
    ]
    for (dist, goods, bids), s in summary.groupby(["distribution", "goods", "bids"], sort=False):
        g = rows[(rows["distribution"] == dist) & (rows["goods"] == goods) & (rows["bids"] == bids)]
        counts = g["status"].value_counts()
        lines.append(
            f"| {dist} | {goods}x{bids} | "
            + " | ".join(_f(v, 2) for v in s["share_bound"])
            + " | "
            + " | ".join(_ms(v) for v in s["ms"])
            + f" | {_ms(float(s['oracle_ms'].iloc[0]))} | "
            f"{counts.get('optimal', 0)} / {counts.get('time_limit', 0)} |"
        )
    lines += [
        "",
        "![ratio against instance size](gap-atlas_files/ratio_vs_size.png)",
        "",
        "![median ratio per cell](gap-atlas_files/median_ratio.png)",
        "",
    ]

    if "lp_greedy" in names:
        comp = published_comparison(rows)
        lines += [
            "## Against the published claim",
            "",
            "Zurel and Nisan (EC 2001) report an average error below 1 % for LP relaxation + greedy + hill "
            "climbing on CATS instances, against CPLEX optima. Here, `lp_greedy` (same scheme: the LP relaxation "
            f"solved approximately and certified within {LP_EPS * 100:g} % of its optimum, as Zurel and Nisan's was, "
            "greedy in LP order, this project's local search) on the instances whose optimum was proven:",
            "",
            "| distribution | proven instances | mean error | max error | below 1 %? |",
            "|---|---|---|---|---|",
        ]
        for _, r in comp.iterrows():
            lines.append(
                f"| {r['distribution']} | {r['instances']} | {100 * r['mean_error']:.2f} % | "
                f"{100 * r['max_error']:.2f} % | {'yes' if r['mean_error'] < PUBLISHED_ERROR else 'no'} |"
            )
        if len(unproven):
            lb = 1 - unproven["ratio_lp_greedy"]
            lines += [
                "",
                f"On the {len(unproven)} unproven instances the error against the proven bound (an upper "
                f"bound on the true error) has mean {100 * lb.mean():.2f} % and maximum {100 * lb.max():.2f} %.",
            ]
        lines.append("")

    lines += ["## The co-simulation's rounds on the same axes", ""]
    if cell is None or not len(cell):
        lines += ["No co-simulation campaign was given (`--cell DIR`).", ""]
    else:
        lines += [
            f"Grey points in the first figure: the {len(cell)} checked auction rounds of {cell_source} "
            "(the committed study results are not part of this checkout, so this small campaign stands in for "
            "them). The co-simulation logs the paper, LOS and local-search welfare per round; `lp_greedy` is "
            "not among the logged values, so it has no grey points.",
            "",
            f"Round sizes: {int(cell['n_tasks'].min())}-{int(cell['n_tasks'].max())} tasks, "
            f"{int(cell['n_bids'].min())}-{int(cell['n_bids'].max())} bids (median {cell['n_bids'].median():.0f}); "
            f"the smallest atlas cell has {min(b for _, b in atlas.sizes)} bids.",
            "",
            "| allocator | rounds | median | p10 | min | share >= 1 - 1/e |",
            "|---|---|---|---|---|---|",
        ]
        for name in ("paper", "los", "local_search"):
            x = cell[f"ratio_{name}"].to_numpy()
            lines.append(
                f"| {_cell(LABELS[name])} | {x.size} | {_f(np.median(x))} | {_f(np.percentile(x, 10))} | "
                f"{_f(x.min())} | {_f(np.mean(x >= GREEDY_BOUND), 3)} |"
            )
        lines.append("")

    lines += [
        "## Worst instance of each cell",
        "",
        "The instance with the lowest ratio of any allocator in each cell, as a CATS file:",
        "",
    ]
    for (dist, goods, bids), (_gen, i, name, ratio) in atlas.worst.items():
        lines.append(
            f"- {dist} {goods}x{bids}: instance {i}, {name} at {ratio:.3f} - "
            f"[`{worst_files[(dist, goods, bids)]}`](gap-atlas_files/{worst_files[(dist, goods, bids)]})"
        )
    lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------- writing
def write_atlas(
    atlas: Atlas, out_dir: str | Path, command: str, cell: pd.DataFrame | None = None, cell_source: str = ""
) -> Path:
    """Rows (``gap-atlas.parquet``), worst instances and figures (``gap-atlas_files/``) and the report
    (``gap-atlas.md``) under ``out_dir``; returns the report's path."""
    out = Path(out_dir)
    files = out / "gap-atlas_files"
    files.mkdir(parents=True, exist_ok=True)
    atlas.rows.to_parquet(out / "gap-atlas.parquet", index=False)
    worst_files = {}
    for (dist, goods, bids), (gen, i, name, ratio) in atlas.worst.items():
        path = files / f"worst_{dist}_{goods}x{bids}.cats"
        write_cats(
            gen.instance,
            path,
            gen.comment(seed=atlas.seed) + f"\ninstance {i}; lowest ratio {ratio!r} "
            f"({name}); regenerate: fatigue-auction gap --generate {dist}:{goods}x{bids} "
            f"--instances {i + 1} --seed {atlas.seed}",
        )
        worst_files[(dist, goods, bids)] = path.name
    for name, image in figures(atlas, cell).items():
        (files / name).write_bytes(image)
    report = out / "gap-atlas.md"
    report.write_text(markdown(atlas, command, machine(), worst_files, cell, cell_source))
    return report


def machine() -> str:
    """CPU model, cores and the solver's version, for the report's header."""
    from importlib.metadata import version

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, highspy {version('highspy')}"
    )


def utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
