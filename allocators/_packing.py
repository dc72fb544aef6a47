"""Compiled approximate solver of the winner-determination LP relaxation, a packing LP.

    max  b.x   s.t.  A x <= 1,  0 <= x <= 1

with one row per task (coefficient 1), per xor group (1) and per capacity-limited agent (duration/capacity,
over every bid naming the agent: a coalition bid has a coefficient in the row of each of its agents).
``A`` has no negative entry, which makes every dual vector ``y >= 0`` give an upper bound and lets any ``x >= 0``
be scaled into feasibility; the solver stops on that certificate (see :func:`packing_lp`).

Method: proximal point on the LP (each step maximises b.x - rho/2 |x - z|^2 around the previous iterate z),
each step approximated by one Gauss-Seidel sweep of ascent on its dual: one row at a time, y_i is set exactly to
where row i's activity meets its bound (a piecewise-linear equation in y_i: a Newton step, checked against the
next breakpoint, safeguarded by bisection). It starts from the LOS greedy allocation and task prices b/|S| of its
winners. With one sweep per step nothing proves convergence, and on some instances (CATS scheduling and
arbitrary, regions at 1000x10000) the gap stalls above a few per cent: the certificate is what the caller trusts.
"""

from __future__ import annotations

import numpy as np

from fatigue_auction.allocators._kernels import (
    RADIX_MIN_BIDS,
    agent_range,
    coalition_ordered_local_search,
    csr_transpose,
    radix_desc_order,
    scan,
)
from fatigue_auction.allocators.jit import njit

# Proximal weight in units where max b_j / |S_j| = 1. Measured at eps 0.02 on instances drawn as bench/wdp.py
# draws them (100x1000, another seed):
# 0.2, 0.3, 0.5 took 15-30, 15-25, 15-20 sweeps on matching (40-65, 35-50, 35-40 on regions); against the exact
# LP's order the mean welfare of 16 instances per family (40x400 and 100x1000) stayed within 0.5 % for 0.3 and 0.5.
RHO = 0.5
# The certificate is computed every this many sweeps (it costs about one sweep), and after every sweep once the
# gap is within 3 eps.
CHECK_EVERY = 5


@njit(cache=True)
def _rows(ptr, tasks, aptr, agents, dur, cap, group, n_tasks, n_groups):
    """The LP's matrix column-wise (``cptr``, ``crow``, ``ccoef``) and row-wise (``rptr``, ``rbid``, ``rcoef``),
    its row count, and which bids the LP must set to 0 (a positive duration against a capacity of 0)."""
    m = ptr.size - 1
    capped = np.full(cap.size, -1, np.int64)
    n_rows = n_tasks + n_groups
    for a in range(cap.size):
        if np.isfinite(cap[a]):
            capped[a] = n_rows
            n_rows += 1
    cptr = np.zeros(m + 1, np.int64)
    zero = np.zeros(m, np.bool_)
    for j in range(m):
        c = ptr[j + 1] - ptr[j] + (1 if group[j] >= 0 else 0)
        q0, q1 = agent_range(j, aptr)
        for q in range(q0, q1):
            a = agents[q]
            if capped[a] >= 0 and dur[j] > 0.0:
                if cap[a] == 0.0:
                    zero[j] = True
                c += 1
        cptr[j + 1] = cptr[j] + (0 if zero[j] else c)
    crow = np.empty(cptr[m], np.int64)
    ccoef = np.ones(cptr[m])
    for j in range(m):
        if zero[j]:
            continue
        p = cptr[j]
        for q in range(ptr[j], ptr[j + 1]):
            crow[p] = tasks[q]
            p += 1
        if group[j] >= 0:
            crow[p] = n_tasks + group[j]
            p += 1
        q0, q1 = agent_range(j, aptr)
        for q in range(q0, q1):
            a = agents[q]
            if capped[a] >= 0 and dur[j] > 0.0:
                crow[p] = capped[a]
                ccoef[p] = dur[j] / cap[a]
                p += 1
    rptr, rbid, src = csr_transpose(cptr, crow, n_rows)
    rcoef = ccoef[src]
    return cptr, crow, ccoef, rptr, rbid, rcoef, n_rows, zero


@njit(cache=True)
def certificate(cptr, crow, ccoef, n_rows, b, z, y):
    """``(x, lower, upper)``: ``z`` scaled into feasibility (each bid divided by the largest overflow of its rows,
    so every row's activity is at most 1), its value b.x, and the dual bound sum(y) + sum_j max(0, b_j - A_j.y)
    (valid for every y >= 0: the dual of the LP with its x <= 1 bounds). lower <= LP optimum <= upper."""
    m = b.size
    act = np.zeros(n_rows)
    for j in range(m):
        for p in range(cptr[j], cptr[j + 1]):
            act[crow[p]] += ccoef[p] * z[j]
    x = np.empty(m)
    lower = 0.0
    upper = 0.0
    for i in range(n_rows):
        upper += y[i]
    for j in range(m):
        over = 1.0
        reduced = b[j]
        for p in range(cptr[j], cptr[j + 1]):
            i = crow[p]
            if act[i] > over:
                over = act[i]
            reduced -= ccoef[p] * y[i]
        x[j] = z[j] / over
        lower += b[j] * x[j]
        if reduced > 0.0:
            upper += reduced
    return x, lower, upper


@njit(cache=True, inline="always")  # a call per row costs as much as the row's work
def _activity(lo, hi, rbid, rcoef, rinv, q, t):
    """Row activity sum_j a_j clip(q_j - a_j t, 0, 1), its slope's magnitude, and the steps to the nearest
    breakpoints above and below t (``rinv`` = 1/a: no division in the loop)."""
    g = 0.0
    s = 0.0
    up = np.inf
    down = -np.inf
    # Branch-free: which piece a bid is on is unpredictable, and mispredictions dominated the sweep.
    for p in range(lo, hi):
        a = rcoef[p]
        v = q[rbid[p]] - a * t
        inside = 0.0 < v < 1.0
        g += a * min(1.0, max(0.0, v))
        s += a * a if inside else 0.0
        w = v - 1.0 if v >= 1.0 else v  # distance to the breakpoint above (scaled by a)
        up = min(up, w * rinv[p] if v > 0.0 else np.inf)
        u = v - 1.0 if inside else v  # the breakpoint below
        down = max(down, u * rinv[p] if v < 1.0 else -np.inf)
    return g, s, up, down


@njit(cache=True)
def _row_solve(lo, hi, rbid, rcoef, rinv, q, tmin, g, s):
    """The smallest t >= tmin with row activity at most 1 after q_j -= a_j t (activity exactly 1 unless
    t = tmin), given the activity ``g`` and slope ``s`` at t = 0 where one Newton step does not settle it:
    Newton steps safeguarded by bisection."""
    if g > 1.0:
        left, right = 0.0, np.inf
    else:
        gm = _activity(lo, hi, rbid, rcoef, rinv, q, tmin)[0]
        if gm <= 1.0:
            return tmin
        left, right = tmin, 0.0
    t = 0.0
    for _ in range(60):
        if g > 1.0:
            left = t
        else:
            right = t
        step = (g - 1.0) / s if s > 0.0 else (np.inf if g > 1.0 else -np.inf)
        t = t + step
        if not left < t < right:
            t = 0.5 * (left + right) if np.isfinite(right) else max(2.0 * left, left + 1.0)
        g, s, _, _ = _activity(lo, hi, rbid, rcoef, rinv, q, t)
        if abs(g - 1.0) <= 1e-12:
            return t
    return t if g <= 1.0 else right


@njit(cache=True)
def packing_lp(los_order, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups, eps, max_sweeps):
    """``(x, lower, upper, sweeps)``: a feasible x of the LP relaxation with lower = b.x, and a dual bound upper
    >= the LP optimum; it stops at the first certificate with lower >= (1 - eps) upper, so then
    b.x >= (1 - eps) LP, or after ``max_sweeps`` sweeps without that guarantee (the caller checks).
    ``los_order``: the bids by descending b/sqrt(|S|), ties by index (the start is its greedy allocation)."""
    m = values.size
    cptr, crow, ccoef, rptr, rbid, rcoef, n_rows, zero = _rows(
        ptr, tasks, aptr, agents, dur, cap, group, n_tasks, n_groups
    )
    scale = 0.0
    for j in range(m):
        scale = max(scale, values[j] / (ptr[j + 1] - ptr[j]))
    b = values / scale
    for j in range(m):
        if zero[j]:
            b[j] = 0.0
    # Start: the LOS greedy's winners at 1, their tasks priced at b/|S|.
    chosen = np.zeros(m, np.bool_)
    scan(
        los_order,
        ptr,
        tasks,
        aptr,
        agents,
        dur,
        cap,
        group,
        np.full(n_tasks, -1, np.int64),
        np.zeros(cap.size),
        np.full(n_groups, -1, np.int64),
        chosen,
        -1,
        np.empty(m, np.int64),
    )
    z = np.zeros(m)
    y = np.zeros(n_rows)
    for j in range(m):
        if chosen[j] and not zero[j]:
            z[j] = 1.0
            for p in range(ptr[j], ptr[j + 1]):
                y[tasks[p]] = b[j] / (ptr[j + 1] - ptr[j])
    # q_j = z_j + (b_j - A_j.y) / rho: x_j of the proximal step is clip(q_j, 0, 1).
    q = np.empty(m)
    for j in range(m):
        reduced = b[j]
        for p in range(cptr[j], cptr[j + 1]):
            reduced -= ccoef[p] * y[crow[p]]
        q[j] = z[j] + reduced / RHO
    rinv = 1.0 / rcoef
    x, lower, upper = certificate(cptr, crow, ccoef, n_rows, b, z, y)
    sweeps = 0
    check = CHECK_EVERY
    while lower < (1.0 - eps) * upper and sweeps < max_sweeps:
        for i in range(n_rows):
            # The exact step of y_i: the row's activity brought to 1 (or y_i to 0). Within one linear piece
            # the Newton step is exact, the common case once the iterates settle; otherwise _row_solve.
            lo, hi = rptr[i], rptr[i + 1]
            tmin = -y[i] / RHO
            if tmin == 0.0:
                # y_i = 0 stays 0 unless the row is over-full; most such rows are slack, and the activity alone
                # costs half the full pass.
                g = 0.0
                for p in range(lo, hi):
                    g += rcoef[p] * min(1.0, max(0.0, q[rbid[p]]))
                if g <= 1.0 + 1e-12:
                    continue
            g, s, up, down = _activity(lo, hi, rbid, rcoef, rinv, q, 0.0)
            if abs(g - 1.0) <= 1e-12 or (g < 1.0 and tmin == 0.0):
                continue
            t = (g - 1.0) / s if s > 0.0 else 0.0
            if s > 0.0 and g > 1.0 and t <= up:
                pass
            elif s > 0.0 and g < 1.0 and t >= down:
                t = max(t, tmin)
            else:
                t = _row_solve(lo, hi, rbid, rcoef, rinv, q, tmin, g, s)
            if t != 0.0:
                y[i] = max(0.0, y[i] + RHO * t)
                for p in range(rptr[i], rptr[i + 1]):
                    q[rbid[p]] -= rcoef[p] * t
        sweeps += 1
        # The proximal centre moves to the step's solution.
        for j in range(m):
            xj = min(1.0, max(0.0, q[j]))
            q[j] += xj - z[j]
            z[j] = xj
        if sweeps % check == 0 or sweeps == max_sweeps:
            x, lower, upper = certificate(cptr, crow, ccoef, n_rows, b, z, y)
            if lower >= (1.0 - 3.0 * eps) * upper:
                check = 1  # close: a certificate per sweep stops at the first one that passes
    return x, lower * scale, upper * scale, sweeps


@njit(cache=True)
def los_order(ptr, values):
    """Bids by descending b/sqrt(|S|), ties by ascending index (as ``greedy.order_by(los_scores)``)."""
    m = values.size
    scores = np.empty(m)
    for j in range(m):
        scores[j] = values[j] / np.sqrt(np.float64(ptr[j + 1] - ptr[j]))
    return radix_desc_order(scores) if m >= RADIX_MIN_BIDS else np.argsort(-scores, kind="mergesort")


@njit(cache=True)
def lp_order(x, los, digits):
    """Bids by descending x rounded to ``digits``, then by ``los`` (as ``lp_greedy.lp_order``)."""
    keys = np.empty(los.size)
    for k in range(los.size):
        keys[k] = -np.round(x[los[k]], digits)
    return los[np.argsort(keys, kind="mergesort")]


@njit(cache=True, inline="always")  # into the single-agent entry: no call between them
def coalition_lp_greedy_allocation(
    ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups, eps, max_sweeps, digits
):
    """``(certified, winners, welfare)``: ``lp_greedy`` in one call (the approximate LP, the LP order, greedy and
    local search); ``certified`` false when the LP was not certified within ``max_sweeps`` (no allocation then)."""
    los = los_order(ptr, values)
    x, lower, upper, _ = packing_lp(
        los, ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups, eps, max_sweeps
    )
    if lower < (1.0 - eps) * upper:
        return False, np.zeros(0, np.int64), 0.0
    winners, welfare = coalition_ordered_local_search(
        lp_order(x, los, digits), ptr, tasks, aptr, agents, dur, cap, group, values, n_tasks, n_groups
    )
    return True, winners, welfare


@njit(cache=True)
def lp_greedy_allocation(ptr, tasks, agent, dur, cap, group, values, n_tasks, n_groups, eps, max_sweeps, digits):
    """``coalition_lp_greedy_allocation`` of an instance without coalitions (``agent``: each bid's one agent)."""
    return coalition_lp_greedy_allocation(
        ptr, tasks, None, agent, dur, cap, group, values, n_tasks, n_groups, eps, max_sweeps, digits
    )
