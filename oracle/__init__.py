"""The exact winner-determination oracle: HiGHS through highspy (the LP relaxation, the MIP as the fallback), a
compiled Lagrangian search over the agents' capacity knapsacks (the fast path), the earlier compiled branch
and bound for small rounds, and cvxpy (reference)."""

from __future__ import annotations

from fatigue_auction.oracle.branch_bound import EnumerationLimits, branch_and_bound
from fatigue_auction.oracle.cvx import CvxpyOracle, cvxpy_solve
from fatigue_auction.oracle.highs import FAST_OPTIONS, HighsOracle, lp_bound
from fatigue_auction.oracle.lagrange import SearchLimits, lagrangian_search
from fatigue_auction.oracle.result import OPTIMAL, TIME_LIMIT, OracleError, OracleResult

__all__ = [
    "FAST_OPTIONS",
    "OPTIMAL",
    "TIME_LIMIT",
    "CvxpyOracle",
    "EnumerationLimits",
    "HighsOracle",
    "OracleError",
    "OracleResult",
    "SearchLimits",
    "branch_and_bound",
    "cvxpy_solve",
    "lagrangian_search",
    "lp_bound",
]
