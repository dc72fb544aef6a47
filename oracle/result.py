"""What an exact solve returns, whichever path produced it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OPTIMAL = "optimal"
TIME_LIMIT = "time_limit"


class OracleError(RuntimeError):
    """The solver ended in a state that gives no trustworthy answer (an error, a numerical failure)."""


@dataclass(frozen=True)
class OracleResult:
    """Outcome of one exact solve.

    ``objective`` is the welfare of ``winners`` (the best incumbent; NaN when a time limit expired before any
    incumbent was found, with ``winners`` empty). ``dual_bound`` is a proven upper bound on the optimum;
    with status ``optimal`` the two agree to the solver's tolerance. ``ms`` is wall time of build + solve.
    ``certificate`` says what proved optimality: ``mip`` (the solver's branch and bound), ``lagrangian`` (the
    Lagrangian bound over the agents' knapsacks was no better than a known feasible allocation), ``search``
    (the compiled search of :mod:`oracle.lagrange` finished), ``enumeration`` (the compiled branch and bound of
    :mod:`oracle.branch_bound`, on small instances, on the route without the search), ``lp`` (the LP
    relaxation was no better than a known feasible allocation) or ``all bids`` (every bid wins); see
    :meth:`oracle.HighsOracle.check`.
    """

    winners: np.ndarray
    objective: float
    status: str
    dual_bound: float
    ms: float
    certificate: str = "mip"

    @property
    def optimum(self) -> float | None:
        """The proven optimum, or None when the solve stopped on its time limit."""
        return self.objective if self.status == OPTIMAL else None

    @property
    def has_incumbent(self) -> bool:
        return not math.isnan(self.objective)
