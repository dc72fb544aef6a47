"""Greedy plus local search: start from the better of ``paper`` and ``los``, then improve by single moves.

Moves (see ``_kernels.local_search_pass``): insert one losing bid and evict what it conflicts with (for a
coalition bid, the cheapest winners of each of its agents whose capacity would overflow); drop one winner and
refill greedily. Each sweep either gains or proves a local optimum; the time budget is checked
between sweeps, so it is exceeded by at most one sweep.
"""

from __future__ import annotations

import time

import numpy as np

from fatigue_auction.allocators import _kernels
from fatigue_auction.allocators.greedy import (
    DEFAULT_BACKEND,
    Allocation,
    State,
    fill,
    los_scores,
    order_by,
    paper_scores,
)
from fatigue_auction.allocators.instance import WDPInstance


def local_search(inst: WDPInstance, time_budget: float | None = None, backend: str = DEFAULT_BACKEND) -> Allocation:
    """Improve the better greedy allocation until a local optimum or ``time_budget`` seconds have passed."""
    if backend == "numba" and time_budget is None:
        # The same steps as below in one compiled call (tests check the two paths agree).
        if inst.has_coalitions:
            winners, welfare = _kernels.coalition_local_search_allocation(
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
        else:
            winners, welfare = _kernels.local_search_allocation(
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
        return Allocation(winners, welfare)
    deadline = None if time_budget is None else time.perf_counter() + time_budget
    best: tuple[float, State, np.ndarray] | None = None
    for scores in (paper_scores(inst), los_scores(inst)):
        order = order_by(scores, backend)
        state = State(inst)
        fill(inst, order, state, backend)
        welfare = float(inst.values[state.chosen].sum())
        if best is None or welfare > best[0]:
            best = (welfare, state, order)
    assert best is not None  # both orders were filled
    welfare, state, order = best
    improve(inst, order, state, backend, deadline)
    return state.allocation(inst)


def improve(
    inst: WDPInstance, order: np.ndarray, state: State, backend: str = DEFAULT_BACKEND, deadline: float | None = None
) -> None:
    """Sweep both move types over the maximal allocation in ``state`` (refills follow ``order``) until a
    sweep gains nothing or ``time.perf_counter()`` passes ``deadline``; ``state`` is updated in place."""
    sweep = _kernels.local_search_pass if backend == "numba" else _kernels.local_search_pass.py_func
    rank = np.empty(inst.n_bids, np.int64)
    rank[order] = np.arange(inst.n_bids)
    inc_bids = np.repeat(np.arange(inst.n_bids), inst.bundle_sizes)[np.argsort(inst.bid_tasks, kind="stable")]
    inc_ptr = np.concatenate([[0], np.cumsum(np.bincount(inst.bid_tasks, minlength=inst.n_tasks))])
    lists = _kernels.group_lists if backend == "numba" else _kernels.group_lists.py_func
    grp_ptr, grp_bids = lists(inst.xor_group, inst.n_groups)
    eps = 1e-12 * max(1.0, float(inst.values.sum()))
    while deadline is None or time.perf_counter() < deadline:
        gained = sweep(
            order,
            rank,
            inc_ptr,
            inc_bids,
            grp_ptr,
            grp_bids,
            inst.bid_ptr,
            inst.bid_tasks,
            *inst.kernel_agents,
            inst.durations,
            inst.capacities,
            inst.xor_group,
            inst.values,
            state.task_owner,
            state.used,
            state.group_owner,
            state.chosen,
            eps,
        )
        if gained <= 0.0:
            break
