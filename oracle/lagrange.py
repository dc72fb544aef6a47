"""Exact winner determination by a Lagrangian bound over the agents' capacity knapsacks and a compiled search.

The twin's rounds have few agents (5 in the shift cell), each with a capacity (its commitment horizon) that
holds one to three of its bids, so an optimum has few winners even when there are hundreds of bids. The LP
relaxation is weak there (a capacity row takes a fraction of a task: 17 % above the optimum at the median
logged shift round), which left HiGHS's MIP to do the work. Here the task rows are priced instead:

    L(lam) = sum_t lam_t + sum_a K_a(lam),    lam >= 0,

where ``K_a`` is the best 0/1 knapsack of agent ``a``'s bids (task-disjoint among themselves; the xor groups
dropped) under the reduced values ``r_j = b_j - lam(S_j)``; a coalition bid is an item of each of its agents'
knapsacks, with a share of its reduced value each (``mu``, moved by the same ascent towards the agents
agreeing on it).
Every feasible allocation is worth at most ``L(lam)`` for every ``lam >= 0`` (its tasks' prices are in the
first sum, what is left of each winner's value in the knapsacks it fits), and the knapsacks are solved as
integer problems, so the bound is at least as tight as the LP's (on the logged shift rounds that needed a
search: 0 % above the optimum at the median nominal round, 0.5 % at the 90th percentile; the LP 11 % and
22 %). A subgradient ascent from second-price task prices lowers it, each step's subproblem choice made into a
feasible allocation (a Lagrangian heuristic) that may improve the incumbent; when the bound reaches the best
allocation's welfare, that is optimal (certificate ``lagrangian``). Otherwise, with the best prices found:

- reduced-cost fixing: a bid whose forced inclusion cannot lift the bound above the best allocation (it adds at
  most the shares of its slots that the subproblems left out) is in no better allocation, and is left out;
- a compiled depth-first search over the other bids. A node's bound is its welfare plus the prices of the tasks
  that its undecided bids that still fit can win plus the agents' knapsacks over those bids. It branches (take,
  then leave) on a bid that the node's subproblems disagree on (a coalition bid whose agents' slots differ, a
  task or an xor group chosen twice, a partner over its capacity); where they agree, their choice is a
  feasible allocation, which settles the node when it reaches the bound, else it branches on the best bid that
  could win a priced task left free. A proven optimum when it finishes (certificate ``search``).

Knapsacks are solved exactly by a small depth-first search with the fractional bound (items in ratio order),
within a node budget; past it, the fractional knapsack's value stands in (still an upper bound).

Feasibility is the one of ``WDPInstance.violations`` (capacity within ``CAPACITY_TOL`` relative), as in
:mod:`oracle.branch_bound`. An allocation replaces the best only when it is better by more than
``IMPROVE_TOL`` of the summed values, and a node is pruned only when its bound is no better than that, so a
proven optimum never loses to rounding.

Ties (``tie_tol`` > 0, the exact method's, which allocates the oracle's winners): an incumbent that the root
bound proves optimal is kept (as :class:`oracle.HighsOracle` keeps one that the LP proves optimal). Otherwise,
once the optimum is known (the heuristic's, proven by the root bound, or the search's), the allocation chosen
is, among those worth at least ``optimum - tie_tol * max(1, |optimum|)``, the one whose winner indicator vector
``(x_0, x_1, ...)`` is lexicographically greatest: bid 0 wins if any tied allocation has it, then bid 1 if any
tied allocation with that choice has it, and so on. A second search with the same bound and branching finds
it: it prunes only below the threshold and never settles a node by its subproblems' choice, so it meets every
tied allocation, and keeps the greatest. With ``tie_tol`` = 0 the search keeps the first optimum it finds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fatigue_auction.allocators.instance import CAPACITY_TOL, WDPInstance
from fatigue_auction.allocators.jit import njit
from fatigue_auction.oracle.branch_bound import IMPROVE_TOL

# Subgradient ascent: at most this many steps; the step factor halves after STALL steps without a lower bound,
# and the ascent stops once it falls below MIN_THETA.
MAX_ITERATIONS = 60
STALL = 4
MIN_THETA = 1e-3
# Nodes of one knapsack search before its fractional value stands in for it.
KNAPSACK_NODES = 2000

ROOT, SEARCH, INCOMPLETE = 0, 1, 2  # how run() ended: bound closed at the root, search finished, budget spent

# The search's default budget, in bid visits: a node's bound visits every candidate bid of the search once (its
# fit, then its slot in a knapsack), so a node costs about its candidates' number; the budget is the nodes times
# the candidates. Measured on logged shift rounds (bench/oracle_rounds.py): see SearchLimits.
DEFAULT_WORK = 50_000


# The tie rule's tolerance (relative, absolute floor of the same size): allocations this close to the optimum
# count as tied. Ties on the twin's rounds are ties to the last bits (a robot bundle valued at exactly the sum of
# its parts, summed in another order), so this is far above rounding and far below any welfare that matters;
# the exact method's welfare then stays within it of the maximum.
RULE_TIE_TOL = 1e-9


@dataclass(frozen=True)
class SearchLimits:
    """How :class:`oracle.HighsOracle` runs the Lagrangian search: its budget, after which it hands the round to
    HiGHS's MIP (warm-started with the best allocation it found), so that a round the bound leaves open costs at
    most the budget more than the MIP alone. ``max_work``: the budget in bid visits (nodes times the search's
    candidate bids, :data:`DEFAULT_WORK`), for the optimum's search and the tie rule's together, so that a
    large round gets fewer nodes than a small one (a node of a 500-bid round costs about ten of a 50-bid
    one). ``max_nodes``: a cap on the nodes whatever the round's size. The budget is counted, not timed, so
    which route proves a round does not depend on the machine or its load. ``tie_tol``: the tie rule's
    tolerance, used when ties matter (``EnumerationLimits.tie_tol`` > 0, as the master sets it for the exact
    method)."""

    max_nodes: int = 200_000
    max_work: int = DEFAULT_WORK
    tie_tol: float = RULE_TIE_TOL

    def __post_init__(self) -> None:
        if self.max_nodes < 1 or self.max_work < 1 or not self.tie_tol > 0:
            raise ValueError(f"search limits must be max_nodes >= 1, max_work >= 1 and tie_tol > 0, got {self}")


@dataclass(frozen=True)
class LagrangianResult:
    """Winning bid indices (ascending) of the best allocation found; ``complete``: proven optimal (by the
    root bound, ``certificate`` "lagrangian", or by the finished search, "search"); ``bound``: the best
    Lagrangian bound (an upper bound on the optimum); ``nodes``: search nodes; ``fixed``: bids left out by
    reduced-cost fixing; ``iterations``: subgradient steps."""

    winners: np.ndarray
    complete: bool
    certificate: str
    bound: float
    nodes: int
    fixed: int
    iterations: int


def lagrangian_search(
    inst: WDPInstance,
    incumbent: np.ndarray,
    max_nodes: int = 200_000,
    tie_tol: float = 0.0,
    max_work: int = 2**62,
) -> LagrangianResult:
    """Maximise welfare over the feasible allocations of ``inst`` from the feasible ``incumbent`` (bid indices);
    with ``tie_tol`` > 0 the tied allocation of the rule above is returned (see the module's docstring). The
    search stops, incomplete, past ``max_nodes`` nodes or ``max_work`` bid visits (see :class:`SearchLimits`)."""
    incumbent = np.asarray(incumbent, dtype=np.int64)
    winners, status, bound, nodes, fixed, iterations = _run(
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
        float(tie_tol),
        int(max_nodes),
        int(max_work),
        MAX_ITERATIONS,
        KNAPSACK_NODES,
    )
    certificate = ("lagrangian", "search", "")[status]
    return LagrangianResult(
        winners, status != INCOMPLETE, certificate, float(bound), int(nodes), int(fixed), int(iterations)
    )


_warm: list[bool] = []  # non-empty once warmed up


def warm_up_lagrangian() -> None:
    """One tiny search per process (with and without coalitions), so that loading the compiled code from
    numba's cache happens when an oracle is built, not in its first round; the instance's compiled feasibility
    check too, which :meth:`oracle.HighsOracle.check` calls first (its loading took 19 ms of the first round)."""
    if not _warm:
        inst = WDPInstance.from_bids(
            3, [(0, [0, 1], 2.0, 1.0), (1, [1, 2], 2.5, 1.0), (0, [0, 2], 2.0, 1.0)], capacities=[1.0, 1.0]
        )
        lagrangian_search(inst, np.array([0]), tie_tol=1e-6)
        joint = WDPInstance.from_bids(
            2, [(0, [0], 2.0, 1.0, -1, (1,)), (1, [1], 1.0, 1.0), (0, [1], 1.5, 1.0)], capacities=[1.0, 1.0]
        )
        lagrangian_search(joint, np.array([0]), tie_tol=1e-6)
        inst.is_feasible(np.array([0]))
        joint.is_feasible(np.array([0]))
        _warm.append(True)


# --------------------------------------------------------------------------------------------- compiled code
# A bid's agents are its slots q = aptr[j]..aptr[j+1]-1 (the lead agent's first); every slot is an item of its
# agent's knapsack with the bid's duration and a share of the bid's reduced value: the partners' slots mu_q, the
# lead's slot the rest. Any shares that sum to r_j keep L an upper bound (a winner's slots are feasible for each
# of its agents' knapsacks); the ascent moves mu towards agreement of the slots, as it moves lam towards
# tasks won once.


@njit(cache=True)
def _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed):
    g = group[j]
    if g >= 0 and closed[g]:
        return False
    for q in range(aptr[j], aptr[j + 1]):
        if used[agents[q]] + dur[j] > limit[agents[q]]:
            return False
    free = True
    for p in range(ptr[j], ptr[j + 1]):
        free = free and not taken[tasks[p]]
    return free


@njit(cache=True)
def _fractional(items, start, k, val, wt, room):
    """The fractional knapsack of ``items[start:k]`` (ratio descending) in ``room``."""
    ub = 0.0
    c = room
    for i in range(start, k):
        q = items[i]
        if wt[q] <= c:
            ub += val[q]
            c -= wt[q]
        else:
            ub += val[q] * c / wt[q]
            break
    return ub


@njit(cache=True)
def _knapsack(items, k, val, wt, room, node_cap, x, best_x, step, slot_bid, ptr, tasks, mark):
    """The best 0/1 knapsack of ``items[:k]`` (slots, ratio ``val/wt`` descending, every ``val > 0`` and
    ``0 < wt <= room``) in ``room``, the chosen slots' bids task-disjoint (``mark``: per task, all false on entry
    and exit); returns (value, exact). ``best_x[:k]`` marks the chosen items (of the best found, when the node
    budget ran out: then the value is the fractional knapsack's, an upper bound)."""
    for i in range(k):
        best_x[i] = False
        x[i] = False
    best = 0.0
    cur_v = 0.0
    cur_w = 0.0
    nodes = 0
    i = 0
    step[0] = 0
    while i >= 0:
        if step[i] == 0:
            nodes += 1
            if cur_v > best:
                best = cur_v
                for q in range(k):
                    best_x[q] = x[q]
            if i == k:
                i -= 1
                continue
            if nodes > node_cap:
                for i2 in range(k):  # leave ``mark`` clear
                    if x[i2]:
                        j = slot_bid[items[i2]]
                        for p in range(ptr[j], ptr[j + 1]):
                            mark[tasks[p]] = False
                return max(_fractional(items, 0, k, val, wt, room), best), False
            if cur_v + _fractional(items, i, k, val, wt, room - cur_w) <= best:
                i -= 1
                continue
            step[i] = 1
            q = items[i]
            if cur_w + wt[q] <= room:
                j = slot_bid[q]
                free = True
                for p in range(ptr[j], ptr[j + 1]):
                    free = free and not mark[tasks[p]]
                if free:
                    for p in range(ptr[j], ptr[j + 1]):
                        mark[tasks[p]] = True
                    x[i] = True
                    cur_v += val[q]
                    cur_w += wt[q]
                    i += 1
                    step[i] = 0
                    continue
        if step[i] == 1:
            if x[i]:
                q = items[i]
                j = slot_bid[q]
                for p in range(ptr[j], ptr[j + 1]):
                    mark[tasks[p]] = False
                x[i] = False
                cur_v -= val[q]
                cur_w -= wt[q]
            step[i] = 2
            i += 1
            step[i] = 0
            continue
        i -= 1
    return best, True


@njit(cache=True)
def _bound_part(a, slot_ptr, slots, slot_bid, share, wt, room, usable, work, node_cap, ysl, presorted=False):
    """Agent ``a``'s knapsack over its slots whose bid is ``usable`` and whose share is positive, in ``room``:
    the zero-duration ones all, the others by :func:`_knapsack`; the chosen slots are marked in ``ysl``.
    ``work``: scratch (slot indices, keys, flags, task marks) and the bundles' CSR. ``presorted``: the agent's
    slots are in ratio order already (the search's, whose shares stay fixed), so none are sorted here."""
    scratch, key, x, bx, step, mark, ptr, tasks = work
    total = 0.0
    k = 0
    for p in range(slot_ptr[a], slot_ptr[a + 1]):
        q = slots[p]
        if not usable[slot_bid[q]] or share[q] <= 0.0:
            continue
        if wt[q] <= 0.0 or not np.isfinite(room):
            total += share[q]
            ysl[q] = True
        elif wt[q] <= room:
            scratch[k] = q
            key[k] = -share[q] / wt[q]
            k += 1
    if k == 0:
        return total
    items = scratch[:k] if presorted else scratch[:k][np.argsort(key[:k], kind="mergesort")]
    value, _ = _knapsack(items, k, share, wt, room, node_cap, x, bx, step, slot_bid, ptr, tasks, mark)
    for i in range(k):
        if bx[i]:
            ysl[items[i]] = True
    return total + value


@njit(cache=True)
def _shares(lam, mu, ptr, tasks, aptr, values, r, share):
    """Reduced values ``r`` under the task prices ``lam`` and the slots' shares of them under ``mu``."""
    for j in range(values.size):
        s = values[j]
        for p in range(ptr[j], ptr[j + 1]):
            s -= lam[tasks[p]]
        r[j] = s
        lead = aptr[j]
        share[lead] = s
        for q in range(lead + 1, aptr[j + 1]):
            share[q] = mu[q]
            share[lead] -= mu[q]


@njit(cache=True)
def _lagrangian_value(lam, limit, slot_ptr, slots, slot_bid, share, wt, usable, work, knap, ysl):
    """L(lam, mu) with every agent's full capacity, from the shares; marks the subproblems' choice in ``ysl``."""
    ysl[:] = False
    total = 0.0
    for t in range(lam.size):
        total += lam[t]
    for a in range(limit.size):
        total += _bound_part(a, slot_ptr, slots, slot_bid, share, wt, limit[a], usable, work, knap, ysl)
    return total


@njit(cache=True)
def _run(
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
    max_work,
    max_iterations,
    knap_nodes,
):
    m = values.size
    n_agents = cap.size
    n_slots = agents.size
    limit = np.empty(n_agents)
    for a in range(n_agents):
        c = cap[a]
        limit[a] = c + cap_tol * max(1.0, c) if np.isfinite(c) else np.inf
    slot_bid = np.empty(n_slots, np.int64)
    usable = np.zeros(m, np.bool_)  # bids that fit their agents alone; the others win in no allocation
    for j in range(m):
        ok = True
        for q in range(aptr[j], aptr[j + 1]):
            slot_bid[q] = j
            if dur[j] > limit[agents[q]]:
                ok = False
        usable[j] = ok
    wt = dur[slot_bid]
    # Each agent's slots (CSR).
    slot_ptr = np.zeros(n_agents + 1, np.int64)
    for q in range(n_slots):
        slot_ptr[agents[q] + 1] += 1
    for a in range(n_agents):
        slot_ptr[a + 1] += slot_ptr[a]
    slots = np.empty(n_slots, np.int64)
    fill = slot_ptr[:-1].copy()
    for q in range(n_slots):
        slots[fill[agents[q]]] = q
        fill[agents[q]] += 1
    work = (
        np.empty(n_slots, np.int64),
        np.empty(n_slots),
        np.zeros(n_slots, np.bool_),
        np.zeros(n_slots, np.bool_),
        np.zeros(n_slots + 1, np.int8),
        np.zeros(n_tasks, np.bool_),
        ptr,
        tasks,
    )

    best = np.zeros(m, np.bool_)
    best_value = 0.0
    for i in range(incumbent.size):
        best[incumbent[i]] = True
        best_value += values[incumbent[i]]
    total = 0.0
    for j in range(m):
        total += values[j]
    eps = improve_tol * max(1.0, total)

    # Start: each task's second-highest value per task among the bids on it (0 with fewer than two bids); every
    # bid's reduced value to its lead agent.
    first = np.zeros(n_tasks)
    lam = np.zeros(n_tasks)
    for j in range(m):
        if not usable[j]:
            continue
        per_task = values[j] / (ptr[j + 1] - ptr[j])
        for p in range(ptr[j], ptr[j + 1]):
            t = tasks[p]
            if per_task > first[t]:
                lam[t] = first[t]
                first[t] = per_task
            elif per_task > lam[t]:
                lam[t] = per_task
    mu = np.zeros(n_slots)
    by_value = np.argsort(-values, kind="mergesort")
    rep = (np.zeros(n_tasks, np.bool_), np.zeros(n_agents), np.zeros(max(n_groups, 1), np.bool_), np.zeros(m, np.bool_))
    r = np.empty(m)
    share = np.empty(n_slots)
    ysl = np.zeros(n_slots, np.bool_)
    cover = np.zeros(n_tasks)
    best_lam = lam.copy()
    best_mu = mu.copy()
    best_bound = np.inf
    theta = 1.0
    stall = 0
    iterations = 0
    improved = 0  # times the heuristic beat the best allocation
    while iterations < max_iterations:
        iterations += 1
        _shares(lam, mu, ptr, tasks, aptr, values, r, share)
        value = _lagrangian_value(lam, limit, slot_ptr, slots, slot_bid, share, wt, usable, work, knap_nodes, ysl)
        # A Lagrangian heuristic: the subproblems' choice made feasible (its bids by value, each if it still
        # fits), then filled by value; a better allocation replaces the best (and tightens the step below).
        found = _repair(by_value, ysl, ptr, tasks, aptr, agents, dur, group, limit, usable, values, rep)
        if found > best_value + eps:
            best_value = found
            best[:] = rep[3]
            improved += 1
        if value < best_bound:
            best_bound = value
            best_lam[:] = lam
            best_mu[:] = mu
            stall = 0
        else:
            stall += 1
            if stall >= STALL:
                theta *= 0.5
                stall = 0
        if best_bound <= best_value + eps or theta < MIN_THETA:
            break
        # Subgradient: tasks won other than once (by lead slots), slots that disagree with their lead's.
        cover[:] = 0.0
        norm = 0.0
        for j in range(m):
            lead = aptr[j]
            if ysl[lead]:
                for p in range(ptr[j], ptr[j + 1]):
                    cover[tasks[p]] += 1.0
            for q in range(lead + 1, aptr[j + 1]):
                g = (1.0 if ysl[q] else 0.0) - (1.0 if ysl[lead] else 0.0)
                norm += g * g
        for t in range(n_tasks):
            g = 1.0 - cover[t]
            if g > 0.0 and lam[t] <= 0.0:
                continue  # a free task already priced at 0 cannot go lower
            norm += g * g
        if norm == 0.0:
            break  # the subproblems agree on a packing of the tasks: nothing to move
        s = theta * (value - best_value) / norm
        for t in range(n_tasks):
            lam[t] = max(0.0, lam[t] - s * (1.0 - cover[t]))
        for j in range(m):
            lead = aptr[j]
            for q in range(lead + 1, aptr[j + 1]):
                mu[q] -= s * ((1.0 if ysl[q] else 0.0) - (1.0 if ysl[lead] else 0.0))
    certified = best_bound <= best_value + eps
    if certified and (tie_tol <= 0.0 or improved == 0):
        return np.flatnonzero(best), ROOT, best_bound, 0, 0, iterations

    lam[:] = best_lam
    mu[:] = best_mu
    _shares(lam, mu, ptr, tasks, aptr, values, r, share)
    bound_root = _lagrangian_value(lam, limit, slot_ptr, slots, slot_bid, share, wt, usable, work, knap_nodes, ysl)
    bound_root = min(bound_root, best_bound)
    # What forcing bid j in can add to the bound: the shares of its slots the subproblems did not choose.
    forced = np.zeros(m)
    for j in range(m):
        for q in range(aptr[j], aptr[j + 1]):
            if not ysl[q]:
                forced[j] += share[q]
    # Each agent's slots in ratio order for the search (its shares stay fixed), as _knapsack takes them.
    ratio = np.empty(n_slots)
    for q in range(n_slots):
        ratio[q] = -share[q] / wt[q] if wt[q] > 0.0 else -np.inf
    sorted_slots = slots.copy()
    for a in range(n_agents):
        part = slots[slot_ptr[a] : slot_ptr[a + 1]]
        sorted_slots[slot_ptr[a] : slot_ptr[a + 1]] = part[np.argsort(ratio[part], kind="mergesort")]
    args = (ptr, tasks, aptr, agents, dur, group, values, r, lam, limit, slot_ptr, sorted_slots, slot_bid, share, wt)
    # Reduced-cost fixing against the best allocation, then the search (unless the root bound proved the
    # heuristic's allocation optimal: then only the tie rule's search runs).
    keep = np.zeros(m, np.bool_)
    for j in range(m):
        keep[j] = usable[j] and bound_root + forced[j] > best_value + eps
    fixed = m - int(keep.sum())
    nodes = 0
    spent = 0  # bid visits
    if not certified:
        cand = np.flatnonzero(keep)
        cand = cand[np.argsort(-r[cand], kind="mergesort")]
        best_value, nodes, st = _search(
            best, best_value, eps, max_nodes, max_work, cand, args, n_groups, work, knap_nodes, False, 0.0
        )
        spent = nodes * cand.size
        if st == 1:
            return np.flatnonzero(best), INCOMPLETE, bound_root, nodes, fixed, iterations
    if tie_tol > 0.0:
        # The tie rule: the lexicographically greatest allocation worth at least the threshold (bids that can be
        # in none fixed out as above).
        threshold = best_value - tie_tol * max(1.0, abs(best_value))
        for j in range(m):
            keep[j] = usable[j] and bound_root + forced[j] + eps >= threshold
        cand = np.flatnonzero(keep)
        cand = cand[np.argsort(-r[cand], kind="mergesort")]
        _, more, st = _search(
            best,
            best_value,
            eps,
            max(max_nodes - nodes, 1),
            max(max_work - spent, 1),
            cand,
            args,
            n_groups,
            work,
            knap_nodes,
            True,
            threshold,
        )
        nodes += more
        if st == 1:
            return np.flatnonzero(best), INCOMPLETE, bound_root, nodes, fixed, iterations
    return np.flatnonzero(best), ROOT if certified else SEARCH, bound_root, nodes, fixed, iterations


@njit(cache=True)
def _repair(by_value, ysl, ptr, tasks, aptr, agents, dur, group, limit, usable, values, rep):
    """A feasible allocation (in ``rep[3]``) from the subproblems' choice ``ysl``: its bids (lead slots) in
    ``by_value`` order, each while it fits, then every other usable bid that still fits; returns its welfare."""
    taken, used, closed, chosen = rep
    taken[:] = False
    used[:] = 0.0
    closed[:] = False
    chosen[:] = False
    total = 0.0
    for rnd in range(2):
        for i in range(by_value.size):
            j = by_value[i]
            if chosen[j] or not usable[j] or (rnd == 0 and not ysl[aptr[j]]):
                continue
            if _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed):
                for p in range(ptr[j], ptr[j + 1]):
                    taken[tasks[p]] = True
                for q in range(aptr[j], aptr[j + 1]):
                    used[agents[q]] += dur[j]
                if group[j] >= 0:
                    closed[group[j]] = True
                chosen[j] = True
                total += values[j]
    return total


@njit(cache=True)
def _lex_greater(a, b):
    """Whether indicator vector ``a`` is lexicographically greater than ``b`` (at the first bid where they
    differ, ``a`` has it)."""
    for j in range(a.size):
        if a[j] != b[j]:
            return a[j]
    return False


@njit(cache=True)
def _node_bound(cand, decided, args, taken, used, closed, usable, coverable, work, knap_nodes, ysl):
    """A node's bound beyond its welfare: the prices of the tasks that an undecided bid of ``cand`` still fitting
    could win (the others' prices bound nothing), plus each agent's knapsack of shares over those bids' slots
    (marked in ``ysl``: the subproblems' choice). Sets ``usable`` (for the bids of ``cand``) and
    ``coverable``."""
    ptr, tasks, aptr, agents, dur, group = args[:6]
    lam, limit, slot_ptr, slots, slot_bid, share, wt = args[8:]
    coverable[:] = False
    for i in range(cand.size):
        j = cand[i]
        for q in range(aptr[j], aptr[j + 1]):
            ysl[q] = False
        ok = not decided[j] and _fits(j, ptr, tasks, aptr, agents, dur, group, limit, taken, used, closed)
        usable[j] = ok
        if ok:
            for p in range(ptr[j], ptr[j + 1]):
                coverable[tasks[p]] = True
    bound = 0.0
    for t in range(lam.size):
        if coverable[t]:
            bound += lam[t]
    for a in range(limit.size):
        room = limit[a] - used[a]
        bound += _bound_part(a, slot_ptr, slots, slot_bid, share, wt, room, usable, work, knap_nodes, ysl, True)
    return bound


@njit(cache=True)
def _branch_bid(cand, args, used, ysl, cover, load, cnt):
    """The bid to branch on at a node whose subproblems chose ``ysl``: the best (reduced value) bid whose slots
    disagree, else a chosen bid on a task chosen twice, on an agent over its capacity or in an xor group chosen
    twice; -1 when the choice is a feasible allocation. ``cover``, ``load``, ``cnt``: scratch per task, agent
    and group."""
    ptr, tasks, aptr, agents, dur, group = args[:6]
    r, limit = args[7], args[9]
    pick = -1
    for i in range(cand.size):
        j = cand[i]
        for q in range(aptr[j] + 1, aptr[j + 1]):
            if ysl[q] != ysl[aptr[j]] and (pick < 0 or r[j] > r[pick]):
                pick = j
    if pick >= 0:
        return pick
    cover[:] = 0
    load[:] = used
    cnt[:] = 0
    for i in range(cand.size):
        j = cand[i]
        if ysl[aptr[j]]:
            for p in range(ptr[j], ptr[j + 1]):
                cover[tasks[p]] += 1
            for q in range(aptr[j], aptr[j + 1]):
                load[agents[q]] += dur[j]
            if group[j] >= 0:
                cnt[group[j]] += 1
    for i in range(cand.size):
        j = cand[i]
        if not ysl[aptr[j]]:
            continue
        bad = group[j] >= 0 and cnt[group[j]] > 1
        for p in range(ptr[j], ptr[j + 1]):
            if cover[tasks[p]] > 1:
                bad = True
        for q in range(aptr[j], aptr[j + 1]):
            if load[agents[q]] > limit[agents[q]]:
                bad = True
        if bad and (pick < 0 or r[j] > r[pick]):
            pick = j
    return pick


@njit(cache=True)
def _take(j, args, taken, used, closed, chosen, used_before):
    ptr, tasks, aptr, agents, dur, group = args[0], args[1], args[2], args[3], args[4], args[5]
    for p in range(ptr[j], ptr[j + 1]):
        taken[tasks[p]] = True
    for q in range(aptr[j], aptr[j + 1]):
        used_before[q] = used[agents[q]]
        used[agents[q]] += dur[j]
    if group[j] >= 0:
        closed[group[j]] = True
    chosen[j] = True


@njit(cache=True)
def _release(j, args, taken, used, closed, chosen, used_before):
    ptr, tasks, aptr, agents, group = args[0], args[1], args[2], args[3], args[5]
    for p in range(ptr[j], ptr[j + 1]):
        taken[tasks[p]] = False
    for q in range(aptr[j], aptr[j + 1]):
        used[agents[q]] = used_before[q]  # restored exactly (each bid is decided at one depth)
    if group[j] >= 0:
        closed[group[j]] = False
    chosen[j] = False


@njit(cache=True)
def _search(best, best_value, eps, max_nodes, max_work, cand, args, n_groups, work, knap_nodes, rival, threshold):
    """Depth-first search that branches (take, then leave) on a bid the node's subproblems disagree on; a node
    whose subproblems' choice is a feasible allocation is resolved by it when that reaches the bound, else it
    branches on the best bid that could win a priced task the choice leaves free. Improves ``best`` (in place)
    while an allocation beats it by more than ``eps``; returns (best value, nodes, status 0: exhausted, 1:
    ``max_nodes`` nodes or ``max_work`` bid visits, nodes times the candidates, ran out).

    ``rival``: the tie rule instead. Every allocation worth at least ``threshold`` is the chosen set of some
    node (the branching partitions the allocations, and a node is pruned only when its bound is below the
    threshold, never resolved by its subproblems' choice), so keeping the lexicographically greatest chosen set
    above the threshold in ``best`` (which starts as one such allocation) finds the rule's choice."""
    ptr, tasks, aptr, agents = args[:4]
    values, r, lam, limit = args[6:10]
    m = values.size
    n = cand.size
    n_tasks = lam.size
    taken = np.zeros(n_tasks, np.bool_)
    used = np.zeros(limit.size)
    closed = np.zeros(max(n_groups, 1), np.bool_)
    chosen = np.zeros(m, np.bool_)
    decided = np.zeros(m, np.bool_)
    usable = np.zeros(m, np.bool_)
    coverable = np.zeros(n_tasks, np.bool_)
    ysl = np.zeros(agents.size, np.bool_)
    cover = np.zeros(n_tasks, np.int64)
    load = np.zeros(limit.size)
    cnt = np.zeros(max(n_groups, 1), np.int64)
    step = np.zeros(n + 1, np.int8)
    bid_at = np.full(n + 1, -1, np.int64)
    value_at = np.zeros(n + 1)
    used_before = np.zeros(agents.size)
    nodes = 0
    d = 0
    while d >= 0:
        if step[d] == 0:
            nodes += 1
            if nodes > max_nodes or nodes * n > max_work:
                return best_value, nodes, 1
            cur = value_at[d]
            if rival:
                if cur >= threshold and _lex_greater(chosen, best):
                    best_value = cur
                    best[:] = chosen
            elif cur > best_value + eps:
                best_value = cur
                best[:] = chosen
            bound = cur + _node_bound(
                cand, decided, args, taken, used, closed, usable, coverable, work, knap_nodes, ysl
            )
            if (bound + eps < threshold) if rival else (bound <= best_value + eps):
                d -= 1
                continue
            j = _branch_bid(cand, args, used, ysl, cover, load, cnt)
            if j < 0 and rival:
                for i in range(n):  # every allocation must be met: branch on any bid that still fits
                    k = cand[i]
                    if usable[k] and (j < 0 or r[k] > r[j]):
                        j = k
                if j < 0:
                    d -= 1
                    continue
            if j < 0:
                # The subproblems' choice is feasible: an allocation of this subtree.
                value = cur
                for i in range(n):
                    if ysl[aptr[cand[i]]]:
                        value += values[cand[i]]
                if value > best_value + eps:
                    best_value = value
                    best[:] = chosen
                    for i in range(n):
                        if ysl[aptr[cand[i]]]:
                            best[cand[i]] = True
                if bound <= best_value + eps:
                    d -= 1
                    continue
                # It leaves priced tasks free: branch on the best undecided bid that could win one of them (or,
                # with a knapsack past its node budget, on the best undecided bid).
                for i in range(n):
                    k = cand[i]
                    if usable[k] and (j < 0 or r[k] > r[j]):
                        for p in range(ptr[k], ptr[k + 1]):
                            if cover[tasks[p]] == 0 and lam[tasks[p]] > 0.0:
                                j = k
                                break
                if j < 0:
                    for i in range(n):
                        k = cand[i]
                        if usable[k] and (j < 0 or r[k] > r[j]):
                            j = k
                if j < 0:
                    d -= 1
                    continue
            bid_at[d] = j
            step[d] = 1
            decided[j] = True
            _take(j, args, taken, used, closed, chosen, used_before)
            value_at[d + 1] = cur + values[j]
            d += 1
            step[d] = 0
            continue
        if step[d] == 1:
            _release(bid_at[d], args, taken, used, closed, chosen, used_before)
            step[d] = 2
            value_at[d + 1] = value_at[d]
            d += 1
            step[d] = 0
            continue
        decided[bid_at[d]] = False
        d -= 1
    return best_value, nodes, 0
