"""Compiled inner loops of the greedy scan and the local search.

Each kernel is plain Python over numpy arrays that numba compiles (``cache=True``: compiled once per machine,
later processes load the cached machine code). The uncompiled function (``.py_func``) is the pure-numpy
path with identical semantics; it is what runs when numba is missing or ``FATIGUE_AUCTION_NO_NUMBA=1`` (see
``allocators.jit``).

State shared by the kernels (all modified in place):
``task_owner[t]`` winning bid holding task t or -1; ``used[a]`` summed duration of the winners naming agent a;
``group_owner[g]`` winning bid of xor group g or -1; ``chosen[j]`` bid j wins.

The agents of bid j are ``agents[aptr[j]:aptr[j + 1]]`` (the instance's ``bid_agent_ptr``/``bid_agents``): one
for a single agent's bid, several for a coalition's, which fits only if its duration fits every one of them and
uses it from each. On an instance without coalitions the kernels take ``aptr = None`` and ``agents =
bid_agent`` (see :func:`agent_range`; ``WDPInstance.kernel_agents`` gives the pair). The one-call allocators at
the end come in two entry points: the plain name takes ``agent`` alone (an instance without coalitions), so
that the single-agent call costs what it did before coalitions (numba's dispatch costs ~0.2 us per array
argument, ~4 % of a co-simulation round's greedy); the ``coalition_`` name takes the CSR.
"""

from __future__ import annotations

import numpy as np

from fatigue_auction.allocators.jit import njit

# Below this many bids a comparison sort beats the radix sort (call overhead and passes dominate).
RADIX_MIN_BIDS = 1024


@njit(cache=True)
def radix_desc_order(scores):
    """Indices by descending score, ties by ascending index: a stable LSD radix sort of the float bits.

    Same result as ``np.argsort(-scores, kind="stable")`` for positive finite scores (whose IEEE bit patterns
    order like the numbers), but linear time: it is what keeps the large greedy under a millisecond.
    """
    m = scores.size
    top = np.uint64(0x7FF0000000000000)
    keys = top - scores.view(np.uint64)
    order = np.arange(m)
    tmp = np.empty(m, np.int64)
    count = np.zeros(2048, np.int64)
    mask = np.uint64(2047)
    for shift in range(0, 64, 11):
        count[:] = 0
        sh = np.uint64(shift)
        for i in range(m):
            count[(keys[i] >> sh) & mask] += 1
        if count.max() == m:  # every key has this digit: the pass would not move anything
            continue
        s = 0
        for b in range(2048):
            c = count[b]
            count[b] = s
            s += c
        for i in range(m):
            j = order[i]
            d = (keys[j] >> sh) & mask
            tmp[count[d]] = j
            count[d] += 1
        order, tmp = tmp, order
    return order


@njit(cache=True, inline="always")
def agent_range(j, aptr):
    """Bid j's slots in ``agents``: ``aptr[j]:aptr[j + 1]``, or j alone when ``aptr`` is None (an instance
    without coalitions, whose ``agents`` is ``bid_agent``). numba compiles each kernel once per case and prunes
    the other branch, so that the single-agent code is what it was before coalitions."""
    if aptr is None:
        return j, j + 1
    return aptr[j], aptr[j + 1]


@njit(cache=True, inline="always")
def fits_agents(j, aptr, agents, dur, cap, used):
    """Whether bid j's duration fits the remaining capacity of every agent it names."""
    q0, q1 = agent_range(j, aptr)
    for q in range(q0, q1):
        a = agents[q]
        if used[a] + dur[j] > cap[a]:
            return False
    return True


@njit(cache=True, inline="always")
def unbounded_agents(j, aptr, agents, cap):
    """Whether no agent of bid j has a capacity limit."""
    q0, q1 = agent_range(j, aptr)
    for q in range(q0, q1):  # noqa: SIM110 - numba cannot compile all() over a generator
        if cap[agents[q]] != np.inf:
            return False
    return True


@njit(cache=True, inline="always")
def cheapest_winner(a, chosen, stamp, tick, values, aptr, agents):
    """The winner of least value naming agent ``a`` and not stamped ``tick`` (lowest index on ties), or -1."""
    cheapest = -1
    for o in range(chosen.size):
        if chosen[o] and stamp[o] != tick:
            q0, q1 = agent_range(o, aptr)
            for q in range(q0, q1):
                if agents[q] == a:
                    if cheapest < 0 or values[o] < values[cheapest]:
                        cheapest = o
                    break
    return cheapest


@njit(cache=True)
def take(j, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen):
    for p in range(ptr[j], ptr[j + 1]):
        task_owner[tasks[p]] = j
    q0, q1 = agent_range(j, aptr)
    for q in range(q0, q1):
        used[agents[q]] += dur[j]
    if group[j] >= 0:
        group_owner[group[j]] = j
    chosen[j] = True


@njit(cache=True)
def release(j, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen):
    for p in range(ptr[j], ptr[j + 1]):
        task_owner[tasks[p]] = -1
    q0, q1 = agent_range(j, aptr)
    for q in range(q0, q1):
        used[agents[q]] -= dur[j]
    if group[j] >= 0:
        group_owner[group[j]] = -1
    chosen[j] = False


@njit(cache=True)
def scan(order, ptr, tasks, aptr, agents, dur, cap, group, task_owner, used, group_owner, chosen, skip, picked):
    """One pass over ``order`` taking every admissible bid (never ``skip``); picks go to ``picked``.

    Admissibility only ever turns from true to false as bids are taken (tasks fill, capacity is used up,
    groups close), so this single pass equals "repeatedly take the best admissible bid".
    Returns the number of bids picked.
    """
    n = 0
    # Written out rather than calling take(): numba does not inline the call, and it made the scan 5x slower.
    for i in range(order.size):
        j = order[i]
        if j == skip or chosen[j]:
            continue
        g = group[j]
        if g >= 0 and group_owner[g] >= 0:
            continue
        a0, a1 = agent_range(j, aptr)
        free = True
        for q in range(a0, a1):
            a = agents[q]
            if used[a] + dur[j] > cap[a]:
                free = False
                break
        if not free:
            continue
        for p in range(ptr[j], ptr[j + 1]):
            if task_owner[tasks[p]] >= 0:
                free = False
                break
        if not free:
            continue
        for p in range(ptr[j], ptr[j + 1]):
            task_owner[tasks[p]] = j
        for q in range(a0, a1):
            used[agents[q]] += dur[j]
        if g >= 0:
            group_owner[g] = j
        chosen[j] = True
        picked[n] = j
        n += 1
    return n


@njit(cache=True)
def local_search_pass(
    order,
    rank,
    inc_ptr,
    inc_bids,
    grp_ptr,
    grp_bids,
    ptr,
    tasks,
    aptr,
    agents,
    dur,
    cap,
    group,
    values,
    task_owner,
    used,
    group_owner,
    chosen,
    eps,
):
    """One sweep of both move types over a maximal allocation; returns the welfare gained (0: local optimum).

    (a) insert a losing bid, evicting the winners it conflicts with (shared task, same xor group, and while the
        capacity of one of its agents still overflows, that agent's cheapest other winners), then refill greedily;
    (b) drop one winner and refill greedily without it; keep the result only when welfare rises.
    ``rank`` is the inverse of ``order``; ``inc_ptr``/``inc_bids`` list the bids containing each task (CSR),
    ``grp_ptr``/``grp_bids`` the bids of each xor group.
    A move is taken only when it gains more than ``eps``, so the search terminates.
    """
    m = order.size
    gained = 0.0
    stamp = np.zeros(m, np.int64)
    conf = np.empty(m, np.int64)
    picked = np.empty(m, np.int64)
    refill = np.empty(m, np.int64)
    cand = np.empty(m, np.int64)
    # Per agent, what the evictions of the current move give back (coalition instances; 0 between moves).
    freed = np.zeros(0 if aptr is None else used.size)
    tick = 0
    # (a) insertion moves, in score order.
    for i in range(m):
        j = order[i]
        if chosen[j]:
            continue
        tick += 1
        nconf = 0
        loss = 0.0
        for p in range(ptr[j], ptr[j + 1]):
            o = task_owner[tasks[p]]
            if o >= 0 and stamp[o] != tick:
                stamp[o] = tick
                conf[nconf] = o
                nconf += 1
                loss += values[o]
        g = group[j]
        if g >= 0:
            o = group_owner[g]
            if o >= 0 and stamp[o] != tick:
                stamp[o] = tick
                conf[nconf] = o
                nconf += 1
                loss += values[o]
        if values[j] <= loss + eps:
            continue
        # Then, while the capacity of an agent of j overflows, that agent's cheapest other winner.
        feasible = True
        if aptr is None:  # one agent per bid (pruned at compile time on instances with coalitions)
            a = agents[j]
            given = 0.0  # what the evicted bids give back of a's capacity
            for c in range(nconf):
                if agents[conf[c]] == a:
                    given += dur[conf[c]]
            while used[a] - given + dur[j] > cap[a]:
                cheapest = cheapest_winner(a, chosen, stamp, tick, values, aptr, agents)
                if cheapest < 0:
                    feasible = False
                    break
                stamp[cheapest] = tick
                conf[nconf] = cheapest
                nconf += 1
                loss += values[cheapest]
                given += dur[cheapest]
        else:
            for c in range(nconf):
                o = conf[c]
                for q in range(aptr[o], aptr[o + 1]):
                    freed[agents[q]] += dur[o]
            for r in range(aptr[j], aptr[j + 1]):
                if values[j] <= loss + eps:
                    feasible = False
                    break
                a = agents[r]
                while used[a] - freed[a] + dur[j] > cap[a]:
                    cheapest = cheapest_winner(a, chosen, stamp, tick, values, aptr, agents)
                    if cheapest < 0:
                        feasible = False
                        break
                    stamp[cheapest] = tick
                    conf[nconf] = cheapest
                    nconf += 1
                    loss += values[cheapest]
                    for q in range(aptr[cheapest], aptr[cheapest + 1]):
                        freed[agents[q]] += dur[cheapest]
                if not feasible:
                    break
            for c in range(nconf):
                o = conf[c]
                for q in range(aptr[o], aptr[o + 1]):
                    freed[agents[q]] = 0.0
        if not feasible or values[j] <= loss + eps:
            continue
        local = True
        for c in range(nconf):
            release(conf[c], ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
            local = local and unbounded_agents(conf[c], aptr, agents, cap)
        take(j, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
        if local:
            # As in (b): only bids touching the evicted bids' tasks or groups can enter the maximal rest.
            tick += 1
            nc = 0
            for c in range(nconf):
                o = conf[c]
                for p in range(ptr[o], ptr[o + 1]):
                    t = tasks[p]
                    for q in range(inc_ptr[t], inc_ptr[t + 1]):
                        b = inc_bids[q]
                        if stamp[b] != tick:
                            stamp[b] = tick
                            refill[nc] = rank[b]
                            nc += 1
                if group[o] >= 0:
                    for q in range(grp_ptr[group[o]], grp_ptr[group[o] + 1]):
                        b = grp_bids[q]
                        if stamp[b] != tick:
                            stamp[b] = tick
                            refill[nc] = rank[b]
                            nc += 1
            head = refill[:nc]
            head.sort()
            for k in range(nc):
                cand[k] = order[head[k]]
            n = scan(
                cand[:nc], ptr, tasks, aptr, agents, dur, cap, group, task_owner, used, group_owner, chosen, -1, picked
            )
        else:
            n = scan(
                order, ptr, tasks, aptr, agents, dur, cap, group, task_owner, used, group_owner, chosen, -1, picked
            )
        for c in range(n):
            loss -= values[picked[c]]
        gained += values[j] - loss
    # (b) drop one winner and refill without it.
    for i in range(m):
        w = order[i]
        if not chosen[w]:
            continue
        release(w, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
        if unbounded_agents(w, aptr, agents, cap):
            # The allocation was maximal, and w freed only its tasks and its group: only bids touching them
            # can enter, and of those only the ones admissible now. Scanning those in score order gives the same
            # refill as a full scan, in far less time; when their values cannot outweigh w's, the move is
            # rejected without a scan.
            tick += 1
            nc = 0
            total = 0.0
            for p in range(ptr[w], ptr[w + 1]):
                t = tasks[p]
                for q in range(inc_ptr[t], inc_ptr[t + 1]):
                    b = inc_bids[q]
                    if stamp[b] != tick:
                        stamp[b] = tick
                        if (
                            b == w
                            or (group[b] >= 0 and group_owner[group[b]] >= 0)
                            or not fits_agents(b, aptr, agents, dur, cap, used)
                        ):
                            continue
                        free = True
                        for r in range(ptr[b], ptr[b + 1]):
                            if task_owner[tasks[r]] >= 0:
                                free = False
                                break
                        if free:
                            conf[nc] = rank[b]
                            nc += 1
                            total += values[b]
            if group[w] >= 0:
                for q in range(grp_ptr[group[w]], grp_ptr[group[w] + 1]):
                    b = grp_bids[q]
                    if stamp[b] != tick:
                        stamp[b] = tick
                        if (
                            b == w
                            or (group[b] >= 0 and group_owner[group[b]] >= 0)
                            or not fits_agents(b, aptr, agents, dur, cap, used)
                        ):
                            continue
                        free = True
                        for r in range(ptr[b], ptr[b + 1]):
                            if task_owner[tasks[r]] >= 0:
                                free = False
                                break
                        if free:
                            conf[nc] = rank[b]
                            nc += 1
                            total += values[b]
            if total <= values[w] + 0.5 * eps:
                take(w, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
                continue
            head = conf[:nc]
            head.sort()
            for k in range(nc):
                cand[k] = order[head[k]]
            candidates = cand[:nc]
        else:
            candidates = order[:m]
        n = scan(
            candidates, ptr, tasks, aptr, agents, dur, cap, group, task_owner, used, group_owner, chosen, w, picked
        )
        gain = -values[w]
        for c in range(n):
            gain += values[picked[c]]
        if gain > eps:
            gained += gain
            # w may fit again (freed capacity not all used): restore maximality.
            n = scan(
                order, ptr, tasks, aptr, agents, dur, cap, group, task_owner, used, group_owner, chosen, -1, picked
            )
            for c in range(n):
                gained += values[picked[c]]
        else:
            for c in range(n):
                release(picked[c], ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
            take(w, ptr, tasks, aptr, agents, dur, group, task_owner, used, group_owner, chosen)
    return gained


# ---------------------------------------------------------------------------------------------------------
# Whole allocators in one call. On the co-simulation's rounds (a handful of bids) the numpy set-up around the
# kernels above (scores, sort, state arrays, incidence lists: a dozen small array operations) cost more than
# the kernels themselves; these run the same steps in compiled code. greedy.py / local_search.py keep the
# step-by-step path (the pure-numpy backend, and local search with a time budget); tests check both agree.


@njit(cache=True)
def _block_sum(a, lo, n):
    # numpy's pairwise summation on one block of at most 128: 8 accumulators, then the remainder.
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _split(n):
    half = n // 2
    return half - half % 8


@njit(cache=True)
def numpy_sum(a):
    """``float(a.sum())`` bit for bit (numpy's pairwise order), so welfare ties resolve as in numpy code.

    numpy halves blocks longer than 128 recursively (left sum + right sum); that recursion is unrolled onto
    a stack here, because numba's on-disk cache of a recursive function crashed when loaded.
    """
    if a.size <= 128:  # one block (every co-simulation round): no stack to allocate
        return 0.0 + _block_sum(a, 0, a.size)
    lo_s = np.empty(64, np.int64)
    n_s = np.empty(64, np.int64)
    left = np.empty(64)
    stage = np.zeros(64, np.int64)  # 0: not split yet, 1: left half running, 2: right half running
    top = 0
    lo_s[0], n_s[0] = 0, a.size
    while True:
        n = n_s[top]
        if n > 128 and stage[top] == 0:
            stage[top] = 1
            top += 1
            lo_s[top], n_s[top], stage[top] = lo_s[top - 1], _split(n), 0
            continue
        r = _block_sum(a, lo_s[top], n)
        top -= 1
        while top >= 0:  # hand r to the parent frames
            if stage[top] == 1:
                left[top] = r
                stage[top] = 2
                half = _split(n_s[top])
                top += 1
                lo_s[top], n_s[top], stage[top] = lo_s[top - 1] + half, n_s[top - 1] - half, 0
                break
            r = left[top] + r
            top -= 1
        if top < 0:
            return 0.0 + r


@njit(cache=True)
def greedy_state(los, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups):
    """The greedy allocation by b/|S| (``los`` false) or b/sqrt(|S|), as ``greedy.greedy`` computes it:
    returns ``(order, task_owner, used, group_owner, chosen)``."""
    m = values.size
    scores = np.empty(m)
    for j in range(m):
        size = ptr[j + 1] - ptr[j]
        scores[j] = values[j] / np.sqrt(np.float64(size)) if los else values[j] / size
    # Both orders are by descending score, ties by ascending index (like greedy.order_by).
    order = radix_desc_order(scores) if m >= RADIX_MIN_BIDS else np.argsort(-scores, kind="mergesort")
    task_owner = np.full(n_tasks, -1, np.int64)
    used = np.zeros(cap.size)
    group_owner = np.full(n_groups, -1, np.int64)
    chosen = np.zeros(m, np.bool_)
    scan(
        order,
        ptr,
        tasks,
        aptr,
        agents,
        dur,
        cap,
        group,
        task_owner,
        used,
        group_owner,
        chosen,
        -1,
        np.empty(m, np.int64),
    )
    return order, task_owner, used, group_owner, chosen


@njit(cache=True)
def winners_and_welfare(chosen, values):
    winners = np.flatnonzero(chosen)
    return winners, numpy_sum(values[winners])


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def coalition_greedy_allocation(los, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups):
    """``(winners, welfare)`` of the greedy by b/|S| (``los`` false) or b/sqrt(|S|)."""
    chosen = greedy_state(los, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups)[4]
    return winners_and_welfare(chosen, values)


@njit(cache=True)
def greedy_allocation(los, ptr, tasks, agent, dur, cap, group, values, n_tasks, n_groups):
    """``coalition_greedy_allocation`` of an instance without coalitions (``agent``: each bid's one agent)."""
    return coalition_greedy_allocation(los, ptr, tasks, None, agent, dur, cap, group, values, n_tasks, n_groups)


@njit(cache=True)
def group_lists(group, n_groups):
    """The bids of each xor group in ascending order (CSR: ``grp_bids[grp_ptr[g]:grp_ptr[g + 1]]``)."""
    grp_ptr = np.zeros(n_groups + 1, np.int64)
    for j in range(group.size):
        if group[j] >= 0:
            grp_ptr[group[j] + 1] += 1
    for g in range(n_groups):
        grp_ptr[g + 1] += grp_ptr[g]
    at = grp_ptr[:-1].copy()
    grp_bids = np.empty(grp_ptr[n_groups], np.int64)
    for j in range(group.size):
        if group[j] >= 0:
            grp_bids[at[group[j]]] = j
            at[group[j]] += 1
    return grp_ptr, grp_bids


@njit(cache=True)
def csr_transpose(ptr, cols, n_cols):
    """The transpose of a CSR pattern (row ``j`` holds ``cols[ptr[j]:ptr[j + 1]]``): ``(tptr, trows, src)``,
    column ``c`` holding the rows ``trows[tptr[c]:tptr[c + 1]]`` in ascending order, ``src[k]`` the position in
    ``cols`` of transposed entry ``k`` (to carry values along)."""
    tptr = np.zeros(n_cols + 1, np.int64)
    for p in range(cols.size):
        tptr[cols[p] + 1] += 1
    for c in range(n_cols):
        tptr[c + 1] += tptr[c]
    at = tptr[:-1].copy()
    trows = np.empty(cols.size, np.int64)
    src = np.empty(cols.size, np.int64)
    for j in range(ptr.size - 1):
        for p in range(ptr[j], ptr[j + 1]):
            c = cols[p]
            trows[at[c]] = j
            src[at[c]] = p
            at[c] += 1
    return tptr, trows, src


@njit(cache=True)
def local_optimum(
    order, task_owner, used, group_owner, chosen, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks
):
    """Sweeps of ``local_search_pass`` (refills in ``order``) over the maximal allocation in the state arrays
    until one gains nothing, as ``local_search.improve`` without a deadline; returns ``(winners, welfare)``."""
    m = values.size
    rank = np.empty(m, np.int64)
    for i in range(m):
        rank[order[i]] = i
    inc_ptr, inc_bids, _ = csr_transpose(ptr, tasks, n_tasks)  # bids containing each task, in bid order
    grp_ptr, grp_bids = group_lists(group, group_owner.size)
    eps = 1e-12 * max(1.0, numpy_sum(values))
    while (
        local_search_pass(
            order,
            rank,
            inc_ptr,
            inc_bids,
            grp_ptr,
            grp_bids,
            ptr,
            tasks,
            aptr,
            agents,
            dur,
            cap,
            group,
            values,
            task_owner,
            used,
            group_owner,
            chosen,
            eps,
        )
        > 0.0
    ):
        pass
    return winners_and_welfare(chosen, values)


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def coalition_local_search_allocation(ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups):
    """``(winners, welfare)`` of ``local_search.local_search`` without a time budget: the better greedy
    (paper on ties), then sweeps of ``local_search_pass`` until one gains nothing."""
    best = greedy_state(False, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups)
    other = greedy_state(True, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups)
    if numpy_sum(values[other[4]]) > numpy_sum(values[best[4]]):
        best = other
    order, task_owner, used, group_owner, chosen = best
    return local_optimum(
        order, task_owner, used, group_owner, chosen, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks
    )


@njit(cache=True)
def local_search_allocation(ptr, tasks, agent, dur, cap, group, values, n_tasks, n_groups):
    """``coalition_local_search_allocation`` of an instance without coalitions."""
    return coalition_local_search_allocation(ptr, tasks, None, agent, dur, cap, group, values, n_tasks, n_groups)


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def coalition_ordered_local_search(order, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups):
    """``(winners, welfare)``: the greedy scan of ``order``, then local search to a local optimum (refills in
    ``order``), as ``greedy.fill`` and ``local_search.improve`` compute it."""
    m = values.size
    task_owner = np.full(n_tasks, -1, np.int64)
    used = np.zeros(cap.size)
    group_owner = np.full(n_groups, -1, np.int64)
    chosen = np.zeros(m, np.bool_)
    scan(
        order,
        ptr,
        tasks,
        aptr,
        agents,
        dur,
        cap,
        group,
        task_owner,
        used,
        group_owner,
        chosen,
        -1,
        np.empty(m, np.int64),
    )
    return local_optimum(
        order, task_owner, used, group_owner, chosen, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks
    )


@njit(cache=True)
def ordered_local_search(order, ptr, tasks, agent, dur, cap, group, values, n_tasks, n_groups):
    """``coalition_ordered_local_search`` of an instance without coalitions."""
    return coalition_ordered_local_search(order, ptr, tasks, None, agent, dur, cap, group, values, n_tasks, n_groups)


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def is_feasible_coalitions(winners, ptr, tasks, aptr, agents, dur, cap, group, n_tasks, n_groups, tol):
    """Whether ``WDPInstance.violations(winners)`` is empty (same checks, same capacity slack ``tol``)."""
    m = ptr.size - 1
    seen = np.zeros(m, np.bool_)
    covered = np.zeros(n_tasks, np.bool_)
    used = np.zeros(cap.size)
    closed = np.zeros(n_groups, np.bool_)
    for i in range(winners.size):
        j = winners[i]
        if j < 0 or j >= m or seen[j]:
            return False
        seen[j] = True
        for p in range(ptr[j], ptr[j + 1]):
            if covered[tasks[p]]:
                return False
            covered[tasks[p]] = True
        q0, q1 = agent_range(j, aptr)
        for q in range(q0, q1):
            used[agents[q]] += dur[j]
        g = group[j]
        if g >= 0:
            if closed[g]:
                return False
            closed[g] = True
    for a in range(cap.size):
        c = cap[a]
        if used[a] > c + tol * max(1.0, c if np.isfinite(c) else 0.0):
            return False
    return True


@njit(cache=True)
def is_feasible(winners, ptr, tasks, agent, dur, cap, group, n_tasks, n_groups, tol):
    """``is_feasible_coalitions`` of an instance without coalitions."""
    return is_feasible_coalitions(winners, ptr, tasks, None, agent, dur, cap, group, n_tasks, n_groups, tol)
