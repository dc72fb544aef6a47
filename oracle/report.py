"""Ratio report for one instance: each allocator's welfare against the exact optimum and the LP bound."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass

from fatigue_auction.allocators.greedy import Allocation
from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.oracle.highs import lp_bound as default_lp_bound
from fatigue_auction.oracle.result import OPTIMAL, OracleResult


@dataclass(frozen=True)
class AllocatorScore:
    value: float
    ratio: float
    ms: float


@dataclass(frozen=True)
class GapReport:
    """One instance's line of the gap report (the JSON schema of ``fatigue-auction gap --json``).

    ``ratio`` = value / optimum. When the oracle stopped on its time limit the optimum is unknown and
    ``ratio`` = value / min(dual_bound, lp_bound): a proven lower bound on the true ratio (both bounds are
    >= the optimum).
    """

    file: str
    tasks: int
    bids: int
    optimum: float
    status: str
    dual_bound: float
    lp_bound: float
    oracle_ms: float
    allocators: dict[str, AllocatorScore]

    def to_dict(self) -> dict:
        """Plain data for JSON; NaN (no incumbent) and inf (no bound yet) become None, as JSON has neither."""
        return _finite_or_none(asdict(self))


def _finite_or_none(obj):
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def ratio(value: float, reference: float) -> float:
    """value / reference, with 0/0 = 1 (an instance without bids is solved optimally by anything)."""
    return 1.0 if reference == 0.0 and value == 0.0 else value / reference


def gap_report(
    inst: WDPInstance,
    name: str,
    allocators: Mapping[str, Callable[[WDPInstance], Allocation]],
    solve: Callable[[WDPInstance], OracleResult],
    lp_bound: Callable[[WDPInstance], float] = default_lp_bound,
) -> GapReport:
    result = solve(inst)
    lp = lp_bound(inst)
    reference = result.objective if result.status == OPTIMAL else min(result.dual_bound, lp)
    scores = {}
    for label, allocate in allocators.items():
        t0 = time.perf_counter()
        alloc = allocate(inst)
        ms = (time.perf_counter() - t0) * 1e3
        scores[label] = AllocatorScore(alloc.welfare, ratio(alloc.welfare, reference), ms)
    return GapReport(
        name, inst.n_tasks, inst.n_bids, result.objective, result.status, result.dual_bound, lp, result.ms, scores
    )
