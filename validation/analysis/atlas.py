"""The gap atlas: every allocator's welfare against the exact optimum on the five CATS distributions.

:func:`run_atlas` generates ``instances`` seeded instances per distribution and size, solves each with the
HiGHS oracle under a time limit and runs every allocator on it (:func:`oracle.report.gap_report`), one row
per instance (:data:`ROW_COLUMNS` plus ``value_/ratio_/ms_<allocator>``). Where the oracle did not prove
optimality in time the ratio is taken against min(dual bound, LP bound), a proven lower bound on the true
ratio, and the row's ``certified`` is false. :func:`~fatigue_auction.validation.analysis.atlas_report.write_atlas`
writes the rows (Parquet), the worst instance of each cell (CATS), the figures and the Markdown report; the
co-simulation's own rounds (from a campaign's ``rounds`` table) can be placed on the same axes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, warm_up
from fatigue_auction.allocators.distributions import DISTRIBUTIONS, Generated
from fatigue_auction.allocators.plugged import allocators_named
from fatigue_auction.oracle import OPTIMAL, HighsOracle
from fatigue_auction.oracle.report import gap_report

GREEDY_BOUND = 1 - 1 / math.e  # the study's claimed ratio, not a guarantee of b/|S| (worst case 1/k)
DEFAULT_SIZES: tuple[tuple[int, int], ...] = ((20, 100), (40, 400), (100, 1000), (1000, 10000))
DEFAULT_INSTANCES = 4
DEFAULT_TIME_LIMIT_S = 10.0
DEFAULT_SEED = 2026
ROW_COLUMNS = (
    "distribution",
    "goods",
    "bids",
    "instance",
    "seed",
    "tasks",
    "n_bids",
    "xor_groups",
    "status",
    "certified",
    "optimum",
    "dual_bound",
    "lp_bound",
    "reference",
    "oracle_ms",
    "generate_ms",
)
# Zurel & Nisan (EC 2001): LP relaxation, greedy, hill climbing; average error below 1 % on CATS instances.
PUBLISHED_ERROR = 0.01


def instance_rng(seed: int, distribution: str, goods: int, bids: int, index: int) -> np.random.Generator:
    """The generator of one instance: every instance of a cell can be regenerated on its own."""
    return np.random.default_rng([seed, list(DISTRIBUTIONS).index(distribution), goods, bids, index])


def generate(distribution: str, goods: int, bids: int, index: int, seed: int) -> Generated:
    return DISTRIBUTIONS[distribution](goods, bids, instance_rng(seed, distribution, goods, bids, index))


def instance_label(distribution: str, goods: int, bids: int, index: int, seed: int) -> str:
    return f"{distribution}-{goods}x{bids}-seed{seed}-{index}"


def parse_size(text: str) -> tuple[int, int]:
    """``"100x1000"`` -> (100, 1000)."""
    try:
        goods, bids = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"expected GOODSxBIDS (e.g. 100x1000), got {text!r}") from None
    if goods < 2 or bids < 1:
        raise ValueError(f"need at least 2 goods and 1 bid, got {text!r}")
    return goods, bids


@dataclass
class Atlas:
    """The rows of one atlas run and what produced them."""

    rows: pd.DataFrame
    allocators: list[str]
    sizes: list[tuple[int, int]]
    instances: int
    time_limit: float
    seed: int
    seconds: float
    worst: dict[tuple[str, int, int], tuple[Generated, int, str, float]] = field(default_factory=dict)


def run_atlas(
    sizes: Sequence[tuple[int, int]] = DEFAULT_SIZES,
    distributions: Sequence[str] = tuple(DISTRIBUTIONS),
    instances: int = DEFAULT_INSTANCES,
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    seed: int = DEFAULT_SEED,
    allocators: Sequence[str] = tuple(ALLOCATORS),
    progress: Callable[[str], None] | None = None,
) -> Atlas:
    """Generate, solve and allocate every instance of the grid; the worst instance of each cell (lowest ratio
    of any allocator) is kept for :func:`~fatigue_auction.validation.analysis.atlas_report.write_atlas`.
    ``allocators``: built-in names or plugged allocators (``module:function``, an entry point's name; see
    :func:`~fatigue_auction.allocators.plugged.allocators_named`)."""
    t_start = time.perf_counter()
    oracle = HighsOracle(time_limit=time_limit)
    warm_up()
    oracle.solve(WDPInstance.from_bids(1, [(0, [0], 1.0)]))  # start HiGHS outside the timed solves
    chosen = allocators_named(list(allocators), ALLOCATORS)  # (a plugged one by its label)
    rows: list[dict] = []
    worst: dict[tuple[str, int, int], tuple[Generated, int, str, float]] = {}
    for dist in distributions:
        for goods, bids in sizes:
            for i in range(instances):
                t0 = time.perf_counter()
                gen = generate(dist, goods, bids, i, seed)
                gen_ms = (time.perf_counter() - t0) * 1e3
                inst = gen.instance
                rep = gap_report(
                    inst, instance_label(dist, goods, bids, i, seed), chosen, oracle.solve, lp_bound=oracle.lp_bound
                )
                certified = rep.status == OPTIMAL
                reference = rep.optimum if certified else min(rep.dual_bound, rep.lp_bound)
                row = dict(
                    distribution=dist,
                    goods=goods,
                    bids=bids,
                    instance=i,
                    seed=seed,
                    tasks=inst.n_tasks,
                    n_bids=inst.n_bids,
                    xor_groups=inst.n_groups,
                    status=rep.status,
                    certified=certified,
                    optimum=rep.optimum,
                    dual_bound=rep.dual_bound,
                    lp_bound=rep.lp_bound,
                    reference=reference,
                    oracle_ms=rep.oracle_ms,
                    generate_ms=gen_ms,
                )
                for name, score in rep.allocators.items():
                    row[f"value_{name}"] = score.value
                    row[f"ratio_{name}"] = score.ratio
                    row[f"ms_{name}"] = score.ms
                rows.append(row)
                low_name = min(rep.allocators, key=lambda n: rep.allocators[n].ratio)
                low = rep.allocators[low_name].ratio
                key = (dist, goods, bids)
                if key not in worst or low < worst[key][3]:
                    worst[key] = (gen, i, low_name, low)
                if progress:
                    progress(
                        f"{dist:<10} {goods}x{bids} #{i}: {rep.status:<10} oracle {rep.oracle_ms / 1e3:6.2f} s  "
                        + "  ".join(f"{n} {s.ratio:.3f}" for n, s in rep.allocators.items())
                    )
    return Atlas(
        pd.DataFrame(rows),
        list(chosen),
        list(sizes),
        instances,
        time_limit,
        seed,
        time.perf_counter() - t_start,
        worst,
    )


# -------------------------------------------------------------------------------------------- summaries
def cell_summary(rows: pd.DataFrame, allocators: Iterable[str]) -> pd.DataFrame:
    """One line per (distribution, size, allocator): median, p10 and minimum ratio, share >= 1 - 1/e,
    median time per allocation, and the oracle's proof counts and median time."""
    out = []
    for (dist, goods, bids), g in rows.groupby(["distribution", "goods", "bids"], sort=False):
        for name in allocators:
            r = g[f"ratio_{name}"].to_numpy()
            out.append(
                dict(
                    distribution=dist,
                    goods=goods,
                    bids=bids,
                    allocator=name,
                    instances=len(g),
                    median=float(np.median(r)),
                    p10=float(np.percentile(r, 10)),
                    min=float(r.min()),
                    share_bound=float(np.mean(r >= GREEDY_BOUND)),
                    ms=float(np.median(g[f"ms_{name}"])),
                    proven=int(g["certified"].sum()),
                    oracle_ms=float(np.median(g["oracle_ms"])),
                )
            )
    return pd.DataFrame(out)


def published_comparison(rows: pd.DataFrame, name: str = "lp_greedy") -> pd.DataFrame:
    """Mean error 1 - welfare/optimum of ``name`` per distribution, on proven instances only (the claim is
    against exact optima)."""
    proven = rows[rows["certified"]]
    out = [
        dict(
            distribution=d,
            instances=len(g),
            mean_error=float((1 - g[f"ratio_{name}"]).mean()),
            max_error=float((1 - g[f"ratio_{name}"]).max()),
        )
        for d, g in proven.groupby("distribution", sort=False)
    ]
    if len(proven):
        out.append(
            dict(
                distribution="all",
                instances=len(proven),
                mean_error=float((1 - proven[f"ratio_{name}"]).mean()),
                max_error=float((1 - proven[f"ratio_{name}"]).max()),
            )
        )
    return pd.DataFrame(out)


def cell_rounds(campaign_dir: str | Path) -> pd.DataFrame:
    """The co-simulation's checked rounds from a campaign: size and each logged greedy's ratio."""
    from fatigue_auction.validation.campaign.results import read_table

    cols = ["n_tasks", "n_bids", "value_paper", "value_los", "value_local_search", "optimum", "status"]
    r = read_table(campaign_dir, "rounds", columns=cols)
    r = r[(r["status"] == OPTIMAL) & (r["optimum"] > 0)].copy()
    for name in ("paper", "los", "local_search"):
        r[f"ratio_{name}"] = r[f"value_{name}"] / r["optimum"]
    return r


def campaign_source(campaign_dir: str | Path) -> str:
    """How a campaign was produced, from its manifest: the command, episodes and methods."""
    from fatigue_auction.validation.campaign.results import read_manifest

    m = read_manifest(campaign_dir)
    command = " ".join(["fatigue-auction", *m.get("command", [])[1:]])
    return f"the campaign `{command}` ({len(m['episodes'])} episodes, methods {', '.join(m['methods'])})"
