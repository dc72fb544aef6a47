"""LP-guided greedy (Zurel & Nisan, EC 2001): solve the LP relaxation approximately, take bids in the order of
their LP values, then improve by local search.

The LP relaxation (x in [0, 1]^m, each task in at most one bundle, each agent's capacity over the bids naming
it, coalition bids in the row of every one of their agents, one bid per xor group) is a packing LP. Like
Zurel and Nisan, who used an approximate positive-LP solver, ``lp_relaxation`` solves it approximately (the
compiled solver of ``allocators._packing``) and stops on a certificate: a feasible x and a dual bound U >= LP
with b.x >= (1 - ``LP_EPS``) U, so **b.x >= (1 - eps) times the LP optimum, eps = 0.02**.
When ``MAX_SWEEPS`` sweeps do not reach that certificate (on some CATS scheduling instances), it solves the LP
exactly with HiGHS's dual simplex through scipy (``exact_lp_relaxation``), so the guarantee always holds. On
CATS instances whose LP is integral the exact LP cost about as much as the exact oracle's whole solve
(bench/wdp.py measures both).

Bids are ordered by x_j, ties by b/sqrt(|S|), then by index; the greedy scan takes every admissible bid in that
order, and the local search of ``allocators.local_search`` (insertions with evictions, drop-and-refill, refills in
the same order) runs to a local optimum. The same instance gives the same x, hence the same allocation. x is
feasible, so two bids sharing a task or an xor group cannot both have x_j > 1/2: those bids come first, and
without capacity rows they all win (the welfare is never below their summed value). An integral LP optimum is
no longer returned as it is by construction: x is within eps of the LP's value, not at its vertex (the atlas,
docs/results/gap-atlas.md, measures the resulting ratios).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix, vstack

from fatigue_auction.allocators import _kernels, _packing
from fatigue_auction.allocators.greedy import DEFAULT_BACKEND, Allocation, State, fill, los_scores, order_by
from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.allocators.local_search import improve

# The certified relative gap of the approximate LP. On instances drawn as bench/wdp.py draws them (100x1000, another
# seed), 0.01 took 1.3-1.8x the sweeps of 0.02 (regions, matching), too many for the bench's target on matching;
# at 0.02 the mean welfare of 16 instances per family (40x400, 100x1000) was within 0.4 % of what the exact LP's
# order gives (above it on regions and scheduling, below on the others).
LP_EPS = 0.02
# Sweeps before the exact LP takes over. On bench/wdp.py's 100x1000 instances the approximate LP certified 0.02
# within 0-57 sweeps on random, regions, paths and matching; on scheduling within 151-239 on four of six, and
# not within 400 on two (there the exact LP took 10-20 ms, the oracle's median 1.2-2.1 s in the bench runs).
MAX_SWEEPS = 200

# LP values closer than this count as equal, so that round-off does not decide the order; the LOS score does.
LP_VALUE_DIGITS = 6


@dataclass(frozen=True)
class LPSolution:
    """A feasible x of the LP relaxation with its value ``lower`` = b.x and a bound ``upper`` >= the LP
    optimum (equal when ``exact``)."""

    x: np.ndarray
    lower: float
    upper: float
    exact: bool


def exact_lp_relaxation(inst: WDPInstance) -> np.ndarray:
    """The LP relaxation's optimal x, by HiGHS's dual simplex (one value in [0, 1] per bid)."""
    m = inst.n_bids
    owner = np.repeat(np.arange(m), inst.bundle_sizes)
    rows = [csr_matrix((np.ones(owner.size), (inst.bid_tasks, owner)), shape=(inst.n_tasks, m))]
    upper = [np.ones(inst.n_tasks)]
    capped = np.flatnonzero(np.isfinite(inst.capacities))
    if capped.size:
        # One entry per (bid, agent it names): a coalition bid is in the row of each of its agents.
        bid_of = np.repeat(np.arange(m), np.diff(inst.bid_agent_ptr))
        k = np.flatnonzero(np.isin(inst.bid_agents, capped) & (inst.durations[bid_of] > 0))
        j = bid_of[k]
        rows.append(
            csr_matrix((inst.durations[j], (np.searchsorted(capped, inst.bid_agents[k]), j)), shape=(capped.size, m))
        )
        upper.append(inst.capacities[capped])
    if inst.n_groups:
        j = np.flatnonzero(inst.xor_group >= 0)
        rows.append(csr_matrix((np.ones(j.size), (inst.xor_group[j], j)), shape=(inst.n_groups, m)))
        upper.append(np.ones(inst.n_groups))
    res = linprog(
        -inst.values, A_ub=vstack(rows, format="csr"), b_ub=np.concatenate(upper), bounds=(0.0, 1.0), method="highs-ds"
    )
    if res.status != 0:  # x = 0 is always feasible and the objective bounded: anything else is a solver fault
        raise RuntimeError(f"LP relaxation failed: {res.message}")
    return np.asarray(res.x)


def lp_relaxation(inst: WDPInstance, eps: float = LP_EPS, max_sweeps: int = MAX_SWEEPS) -> LPSolution:
    """A feasible x with b.x >= (1 - eps) times the LP optimum: the approximate solver's, or the exact LP's
    when ``max_sweeps`` sweeps do not certify it."""
    if inst.n_bids == 0:
        return LPSolution(np.zeros(0), 0.0, 0.0, True)
    x, lower, upper, _ = _packing.packing_lp(
        order_by(los_scores(inst)),
        inst.bid_ptr,
        inst.bid_tasks,
        *inst.kernel_agents,
        inst.durations,
        inst.capacities,
        inst.xor_group,
        inst.values,
        inst.n_tasks,
        inst.n_groups,
        eps,
        max_sweeps,
    )
    if lower >= (1.0 - eps) * upper:
        return LPSolution(x, lower, upper, False)
    x = exact_lp_relaxation(inst)
    value = float(inst.values @ x)
    return LPSolution(x, value, value, True)


def lp_order(x: np.ndarray, inst: WDPInstance) -> np.ndarray:
    """Bid indices by descending LP value (rounded to ``LP_VALUE_DIGITS``), then b/sqrt(|S|), then index."""
    return np.lexsort((np.arange(inst.n_bids), -los_scores(inst), -np.round(x, LP_VALUE_DIGITS)))


def lp_greedy(inst: WDPInstance, backend: str = DEFAULT_BACKEND) -> Allocation:
    """Zurel and Nisan's scheme: LP relaxation (approximate, certified within ``LP_EPS``), greedy in LP order,
    local search."""
    if inst.n_bids == 0:
        return Allocation(np.zeros(0, np.int64), 0.0)
    if backend == "numba":
        arrays: tuple[np.ndarray | int, ...]  # the kernels' arguments: with or without the agent CSR
        if inst.has_coalitions:
            arrays = (
                inst.bid_ptr,
                inst.bid_tasks,
                inst.bid_agent_ptr,
                inst.bid_agents,
                inst.durations,
                inst.capacities,
                inst.xor_group,
                inst.values,
                inst.n_tasks,
                inst.n_groups,
            )
            lp_greedy_allocation = _packing.coalition_lp_greedy_allocation
            ordered_local_search = _kernels.coalition_ordered_local_search
        else:  # the lead agents alone: two array arguments fewer to dispatch
            arrays = (
                inst.bid_ptr,
                inst.bid_tasks,
                inst.bid_agent,
                inst.durations,
                inst.capacities,
                inst.xor_group,
                inst.values,
                inst.n_tasks,
                inst.n_groups,
            )
            lp_greedy_allocation = _packing.lp_greedy_allocation
            ordered_local_search = _kernels.ordered_local_search
        certified, winners, welfare = lp_greedy_allocation(*arrays, LP_EPS, MAX_SWEEPS, LP_VALUE_DIGITS)
        if not certified:
            winners, welfare = ordered_local_search(lp_order(exact_lp_relaxation(inst), inst), *arrays)
        return Allocation(winners, welfare)
    order = lp_order(lp_relaxation(inst).x, inst)
    state = State(inst)
    fill(inst, order, state, backend)
    improve(inst, order, state, backend)
    return state.allocation(inst)
