"""Exact winner determination for small instances: a compiled depth-first branch and bound.

The co-simulation's rounds have a handful of bids (median 3, at most 16 on the default scenario), where
HiGHS's MIP costs ~0.7 ms of fixed set-up whatever its options; this search proves the optimum of such an
instance in microseconds. Bids are branched on in descending value (take first, then leave out); a node is
pruned when its welfare plus a bound on what the remaining bids can add is no better than the best allocation
found so far. The bound is the smaller of (a) the summed values of the remaining bids that still fit and
(b) per still-free task, the best value per task among those bids (every bid's value spread evenly over its
tasks, so any allocation of them is worth at most that sum).

Feasibility is the one of ``WDPInstance.violations``: tasks won at most once, at most one winner per xor
group, and the summed durations of the winners naming an agent within its capacity up to ``CAPACITY_TOL``
(relative); a coalition bid fits only if it fits every one of its agents. Both bounds hold as they are for
coalition bids (neither looks at agents).

The search starts from a known feasible allocation (the incumbent) and replaces it only by one better by more
than ``1e-12`` of the summed values, so a proven optimum never loses to rounding in the summation order.
Optionally (``tie_tol``) a second search asks whether another allocation comes within a tolerance of the
optimum: :class:`oracle.HighsOracle` then lets HiGHS's MIP choose among the tied allocations, as it always did.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from fatigue_auction.allocators.instance import CAPACITY_TOL, WDPInstance
from fatigue_auction.allocators.jit import njit

# Relative margin by which a new allocation must beat the best so far (of the summed values of all bids).
IMPROVE_TOL = 1e-12

# Relative distance (absolute floor of the same size) within which another allocation counts as tied with the
# optimum. Ties are common on the co-simulation's rounds (a robot bundle valued at exactly, or to the last
# bit, the sum of its parts), and HiGHS's MIP resolves them its own way: see SearchResult.tied.
TIE_TOL = 1e-6


@dataclass(frozen=True)
class EnumerationLimits:
    """Which instances :class:`oracle.HighsOracle` proves by branch and bound instead of HiGHS's MIP.

    ``max_bids``: larger instances go to HiGHS. ``max_nodes``: a search visiting more nodes stops and hands
    the instance to HiGHS (a safety net: no logged round of the default scenario needed more than 106).
    ``tie_tol``: when another allocation is worth within this (relative) of the optimum, HiGHS's MIP decides
    which of the tied allocations wins, as it did before this search existed; the optimum's value is the
    same either way, but the exact method allocates the winners, so its decisions depend on the choice.
    0 keeps the branch and bound's choice (the incumbent, or the first optimum found).
    """

    max_bids: int = 24
    max_nodes: int = 200_000
    tie_tol: float = TIE_TOL

    def __post_init__(self) -> None:
        if self.max_bids < 0 or self.max_nodes < 1 or not self.tie_tol >= 0:
            raise ValueError(f"enumeration limits must be max_bids >= 0, max_nodes >= 1 and tie_tol >= 0, got {self}")


@dataclass(frozen=True)
class SearchResult:
    """Winning bid indices (ascending) of the best allocation found, and whether the search finished (then it
    is optimal) or stopped at the node limit (then it is only the best seen, at least the incumbent)."""

    winners: np.ndarray
    complete: bool
    nodes: int
    tied: bool = False  # (complete searches with ``tie_tol`` > 0) another allocation is within it of the optimum


def branch_and_bound(
    inst: WDPInstance, incumbent: np.ndarray, max_nodes: int = EnumerationLimits.max_nodes, tie_tol: float = 0.0
) -> SearchResult:
    """Maximise welfare over the feasible allocations of ``inst``, starting from the feasible ``incumbent``
    (bid indices). With ``tie_tol`` > 0, a second search asks whether another allocation is worth within
    ``tie_tol`` (relative) of the optimum (``SearchResult.tied``)."""
    incumbent = np.asarray(incumbent, dtype=np.int64)
    if not inst.is_feasible(incumbent):
        raise ValueError(f"incumbent is infeasible: {'; '.join(inst.violations(incumbent))}")
    if inst.has_coalitions:
        winners, complete, nodes, tied = _coalition_search(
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
            incumbent,
            CAPACITY_TOL,
            IMPROVE_TOL,
            tie_tol,
            max_nodes,
        )
    else:
        winners, complete, nodes, tied = _search(
            inst.bid_ptr,
            inst.bid_tasks,
            inst.bid_agent,
            inst.durations,
            inst.capacities,
            inst.xor_group,
            inst.values,
            inst.n_tasks,
            inst.n_groups,
            incumbent,
            CAPACITY_TOL,
            IMPROVE_TOL,
            tie_tol,
            max_nodes,
        )
    return SearchResult(winners, bool(complete), int(nodes), bool(tied))


@functools.cache
def warm_up_branch_and_bound() -> None:
    """Run one tiny search, once per process (cached), so that loading the compiled code (tens of
    milliseconds from numba's cache) happens when an oracle is built, not in the first round it checks."""
    inst = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.5), (0, [0, 2], 2.0)])
    branch_and_bound(inst, np.array([0]), tie_tol=TIE_TOL)


@njit(cache=True)
def _search(
    ptr, tasks, agent, dur, cap, group, values, n_tasks, n_groups, incumbent, cap_tol, improve_tol, tie_tol, max_nodes
):
    """``_coalition_search`` of an instance without coalitions (``agent``: each bid's one agent)."""
    return _coalition_search(
        ptr,
        tasks,
        None,
        agent,
        dur,
        cap,
        group,
        values,
        n_tasks,
        n_groups,
        incumbent,
        cap_tol,
        improve_tol,
        tie_tol,
        max_nodes,
    )


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def _coalition_search(
    ptr,
    tasks,
    aptr,
    agents,
    dur,
    cap,
    group,
    values,
    n_tasks,
    n_groups,
    incumbent,
    cap_tol,
    improve_tol,
    tie_tol,
    max_nodes,
):
    m = values.size
    limit = np.empty(cap.size)  # the capacity a winning set may reach, as violations() allows it
    for a in range(cap.size):
        c = cap[a]
        limit[a] = c + cap_tol * max(1.0, c) if np.isfinite(c) else np.inf
    order = np.argsort(-values, kind="mergesort")
    best = np.zeros(m, np.bool_)
    best_value = 0.0
    for i in range(incumbent.size):
        best[incumbent[i]] = True
        best_value += values[incumbent[i]]
    total = 0.0
    for j in range(m):
        total += values[j]
    eps = improve_tol * max(1.0, total)
    best_value, nodes, status = _dfs(
        False,
        0.0,
        best,
        best_value,
        eps,
        max_nodes,
        order,
        ptr,
        tasks,
        aptr,
        agents,
        dur,
        group,
        values,
        limit,
        n_tasks,
        n_groups,
    )
    tied = False
    if status == 0 and tie_tol > 0.0:
        threshold = best_value - tie_tol * max(1.0, abs(best_value))
        _, more, status = _dfs(
            True,
            threshold,
            best,
            best_value,
            eps,
            max_nodes - nodes,
            order,
            ptr,
            tasks,
            aptr,
            agents,
            dur,
            group,
            values,
            limit,
            n_tasks,
            n_groups,
        )
        nodes += more
        tied = status == 2
    return np.flatnonzero(best), status != 1, nodes, tied


@njit(cache=True)
def _dfs(
    rival,
    threshold,
    best,
    best_value,
    eps,
    max_nodes,
    order,
    ptr,
    tasks,
    aptr,
    agents,
    dur,
    group,
    values,
    limit,
    n_tasks,
    n_groups,
):
    """Depth-first search over take/leave decisions in ``order``; returns (best value, nodes, status).

    ``rival`` false: improve ``best`` (in place) while an allocation beats it by more than ``eps``; status 0
    when the tree is exhausted. ``rival`` true: look for an allocation other than ``best`` worth at least
    ``threshold``; status 2 when one is found, 0 when there is none. Status 1: ``max_nodes`` ran out.
    """
    m = values.size
    taken = np.zeros(n_tasks, np.bool_)
    used = np.zeros(limit.size)
    closed = np.zeros(n_groups, np.bool_)
    chosen = np.zeros(m, np.bool_)
    per_task = np.zeros(n_tasks)
    # Depth d decides bid order[d]; step[d]: 0 = node not entered, 1 = "take" branch done, 2 = both done.
    step = np.zeros(m + 1, np.int8)
    value_at = np.zeros(m + 1)  # welfare of the decisions above depth d
    # Per (bid, agent) slot of the agent CSR: the agent's used capacity before the bid was taken (restored
    # exactly; each bid is decided at one depth, so its slots are its own).
    used_before = np.zeros(agents.size)
    nodes = 0
    d = 0
    while d >= 0:
        if step[d] == 0:
            nodes += 1
            if nodes > max_nodes:
                return best_value, nodes, 1
            cur = value_at[d]
            if rival:
                if cur >= threshold:
                    for j in range(m):
                        if chosen[j] != best[j]:
                            return best_value, nodes, 2
            elif cur > best_value + eps:
                best_value = cur
                best[:] = chosen
            if d == m:
                d -= 1
                continue
            rest = 0.0
            per_task[:] = 0.0
            for i in range(d, m):
                j = order[i]
                if _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed):
                    rest += values[j]
                    share = values[j] / (ptr[j + 1] - ptr[j])
                    for p in range(ptr[j], ptr[j + 1]):
                        if share > per_task[tasks[p]]:
                            per_task[tasks[p]] = share
            spread = 0.0
            for t in range(n_tasks):
                spread += per_task[t]
            bound = cur + min(rest, spread)
            if (bound < threshold) if rival else (bound <= best_value + eps):
                d -= 1
                continue
            step[d] = 1
            j = order[d]
            if _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed):
                for p in range(ptr[j], ptr[j + 1]):
                    taken[tasks[p]] = True
                q0, q1 = agent_range(j, aptr)
                for q in range(q0, q1):
                    used_before[q] = used[agents[q]]
                    used[agents[q]] += dur[j]
                if group[j] >= 0:
                    closed[group[j]] = True
                chosen[j] = True
                value_at[d + 1] = cur + values[j]
                d += 1
                step[d] = 0
                continue
        if step[d] == 1:
            j = order[d]
            if chosen[j]:
                for p in range(ptr[j], ptr[j + 1]):
                    taken[tasks[p]] = False
                q0, q1 = agent_range(j, aptr)
                for q in range(q0, q1):
                    used[agents[q]] = used_before[q]
                if group[j] >= 0:
                    closed[group[j]] = False
                chosen[j] = False
            step[d] = 2
            value_at[d + 1] = value_at[d]
            d += 1
            step[d] = 0
            continue
        d -= 1
    return best_value, nodes, 0


@njit(cache=True, inline="always")
def agent_range(j, aptr):
    """Bid j's slots in ``agents``: ``aptr[j]:aptr[j + 1]``, or j alone when ``aptr`` is None (an instance without
    coalitions, ``agents`` its ``bid_agent``): numba compiles the search once per case, the other branch pruned
    (as the allocators' kernels do; the oracle keeps its own copy, sharing no private code with them)."""
    if aptr is None:
        return j, j + 1
    return aptr[j], aptr[j + 1]


@njit(cache=True)
def _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed):
    g = group[j]
    if g >= 0 and closed[g]:
        return False
    q0, q1 = agent_range(j, aptr)
    for q in range(q0, q1):
        if used[agents[q]] + dur[j] > limit[agents[q]]:
            return False
    for p in range(ptr[j], ptr[j + 1]):  # noqa: SIM110 - numba cannot compile all() over a generator
        if taken[tasks[p]]:
            return False
    return True
