"""Greedy allocators: sort the bids once by a fixed score, then take every admissible bid in that order.

``paper`` is Algorithm 1 of the study (score b/|S|); ``los`` is Lehmann, O'Callaghan & Shoham's b/sqrt(|S|).
Scores do not change as tasks are taken, so one stable sort plus one scan gives the same allocation as the
literal "rescan all admissible bundles after each pick" loop (see ``allocators.reference``), in
O(m log m + sum |S_j|) time. Ties go to the lower bid index. A coalition bid is admissible only while its
duration fits every agent it names, and winning it uses that duration from each of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fatigue_auction.allocators import _kernels
from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.allocators.jit import HAVE_NUMBA

BACKENDS = ("numba", "python") if HAVE_NUMBA else ("python",)
DEFAULT_BACKEND = BACKENDS[0]


@dataclass(frozen=True)
class Allocation:
    """The winning bid indices (ascending) and their summed value."""

    winners: np.ndarray
    welfare: float


class State:
    """A partial allocation in the arrays the kernels update in place."""

    def __init__(self, inst: WDPInstance):
        self.task_owner = np.full(inst.n_tasks, -1, np.int64)
        self.used = np.zeros(inst.n_agents, np.float64)
        self.group_owner = np.full(inst.n_groups, -1, np.int64)
        self.chosen = np.zeros(inst.n_bids, np.bool_)

    def allocation(self, inst: WDPInstance) -> Allocation:
        winners = np.flatnonzero(self.chosen)
        return Allocation(winners, float(inst.values[winners].sum()))


def paper_scores(inst: WDPInstance) -> np.ndarray:
    return inst.values / inst.bundle_sizes


def los_scores(inst: WDPInstance) -> np.ndarray:
    return inst.values / np.sqrt(inst.bundle_sizes)


def order_by(scores: np.ndarray, backend: str = DEFAULT_BACKEND) -> np.ndarray:
    """Bid indices by descending score, ties by ascending index (both branches give the same order)."""
    if backend == "numba" and scores.size >= _kernels.RADIX_MIN_BIDS:
        return _kernels.radix_desc_order(scores)
    return np.argsort(-scores, kind="stable")


def fill(inst: WDPInstance, order: np.ndarray, state: State, backend: str = DEFAULT_BACKEND) -> int:
    """Take every admissible bid of ``order`` into ``state``; returns how many were taken."""
    scan = _kernels.scan if backend == "numba" else _kernels.scan.py_func
    return scan(
        order,
        inst.bid_ptr,
        inst.bid_tasks,
        *inst.kernel_agents,
        inst.durations,
        inst.capacities,
        inst.xor_group,
        state.task_owner,
        state.used,
        state.group_owner,
        state.chosen,
        -1,
        np.empty(inst.n_bids, np.int64),
    )


def greedy(inst: WDPInstance, scores: np.ndarray, backend: str = DEFAULT_BACKEND) -> Allocation:
    state = State(inst)
    fill(inst, order_by(scores, backend), state, backend)
    return state.allocation(inst)


def compiled_greedy(inst: WDPInstance, los: bool) -> Allocation:
    """The same allocation as ``greedy`` with the paper's or LOS's scores, in one compiled call."""
    if inst.has_coalitions:
        winners, welfare = _kernels.coalition_greedy_allocation(
            los,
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
    else:  # the lead agents alone: two array arguments fewer to dispatch
        winners, welfare = _kernels.greedy_allocation(
            los,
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


def paper(inst: WDPInstance, backend: str = DEFAULT_BACKEND) -> Allocation:
    """Algorithm 1 of the study: greedy by value per task, b/|S|. Worst case 1/k of the optimum."""
    if backend == "numba":
        return compiled_greedy(inst, los=False)
    return greedy(inst, paper_scores(inst), backend)


def los(inst: WDPInstance, backend: str = DEFAULT_BACKEND) -> Allocation:
    """Lehmann-O'Callaghan-Shoham greedy by b/sqrt(|S|)."""
    if backend == "numba":
        return compiled_greedy(inst, los=True)
    return greedy(inst, los_scores(inst), backend)
