"""The same integer program written declaratively in cvxpy (boolean variables, solver HIGHS).

The reference the fast path is tested against: it builds its constraints from the instance through scipy
sparse matrices and shares no model-building code with ``oracle.model``.
"""

from __future__ import annotations

import math
import time
import warnings

import cvxpy as cp
import highspy
import numpy as np
import scipy.sparse as sp

from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.oracle.highs import new_highs
from fatigue_auction.oracle.result import OPTIMAL, TIME_LIMIT, OracleError, OracleResult


def cvxpy_solve(inst: WDPInstance, time_limit: float | None = None) -> OracleResult:
    """Build and solve the winner-determination IP in cvxpy; ``ms`` covers build and solve."""
    t0 = time.perf_counter()
    m = inst.n_bids
    if m == 0:
        return OracleResult(np.zeros(0, np.int64), 0.0, OPTIMAL, 0.0, (time.perf_counter() - t0) * 1e3)
    new_highs()  # keeps HiGHS's one-off banner off stdout
    x = cp.Variable(m, boolean=True)
    # Bid-by-task incidence straight from the CSR bundles; its transpose has one row per task.
    incidence = sp.csr_matrix((np.ones(inst.bid_tasks.size), inst.bid_tasks, inst.bid_ptr), shape=(m, inst.n_tasks))
    constraints = [incidence.T @ x <= 1]
    # Agent-by-bid durations: a coalition bid has its duration in the row of every agent it names.
    bid_of = np.repeat(np.arange(m), np.diff(inst.bid_agent_ptr))
    agent_rows = sp.csr_matrix((inst.durations[bid_of], (inst.bid_agents, bid_of)), shape=(inst.n_agents, m))
    finite = np.isfinite(inst.capacities)
    if finite.any():
        constraints.append(agent_rows[finite] @ x <= inst.capacities[finite])
    grouped = np.flatnonzero(inst.xor_group >= 0)
    if grouped.size:
        groups = sp.csr_matrix((np.ones(grouped.size), (inst.xor_group[grouped], grouped)), shape=(inst.n_groups, m))
        constraints.append(groups @ x <= 1)
    problem = cp.Problem(cp.Maximize(inst.values @ x), constraints)
    opts: dict[str, object] = {"mip_rel_gap": 0.0, "mip_abs_gap": 0.0}
    if time_limit is not None:
        opts["time_limit"] = float(time_limit)
    try:
        with warnings.catch_warnings():
            # cvxpy warns "solution may be inaccurate" on a time limit; the status is handled below instead.
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.HIGHS, **opts)
    except cp.error.SolverError as exc:
        raise OracleError(f"cvxpy/HiGHS failed: {exc}") from exc
    info: object = problem.solver_stats.extra_stats  # HiGHS's HighsInfo (cvxpy's annotation says a dict)
    if not isinstance(info, highspy.HighsInfo):
        raise OracleError(f"cvxpy/HiGHS returned no HighsInfo (got {type(info).__name__})")
    # cvxpy hands HiGHS the negated (minimisation) problem, so HiGHS's dual bound comes back negated.
    bound = -float(info.mip_dual_bound)
    value = x.value
    has_primal = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible and value is not None
    if problem.status == cp.OPTIMAL and has_primal:
        status = OPTIMAL
    elif problem.status == cp.USER_LIMIT:
        status = TIME_LIMIT
    else:
        raise OracleError(f"cvxpy/HiGHS ended with status {problem.status}")
    # Pitfall: on a time limit without an incumbent cvxpy still reports USER_LIMIT with an all-zero vector.
    if has_primal and value is not None:  # (has_primal implies it; said again for the type checker)
        winners = np.flatnonzero(value > 0.5)
        problems = inst.violations(winners)
        if problems:
            raise OracleError(f"cvxpy/HiGHS returned an infeasible allocation: {'; '.join(problems)}")
        objective = inst.welfare(winners)
    else:
        winners, objective = np.zeros(0, np.int64), math.nan
    if status == OPTIMAL and not math.isfinite(bound):
        bound = objective
    return OracleResult(winners, objective, status, bound, (time.perf_counter() - t0) * 1e3)


class CvxpyOracle:
    """``cvxpy_solve`` behind the same ``solve(instance)`` interface as :class:`oracle.HighsOracle`."""

    def __init__(self, time_limit: float | None = None):
        if time_limit is not None and not time_limit > 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {time_limit!r}")
        self.time_limit = time_limit

    def solve(self, inst: WDPInstance) -> OracleResult:
        return cvxpy_solve(inst, self.time_limit)

    def check(self, inst: WDPInstance, incumbent: np.ndarray) -> tuple[OracleResult, float]:
        """The declarative reference always solves the MIP (the incumbent is not used) and takes the LP bound
        from HiGHS: the same contract as :meth:`oracle.HighsOracle.check`."""
        from fatigue_auction.oracle.highs import lp_bound

        return self.solve(inst), lp_bound(inst)
