"""The exact oracle through highspy: one Highs object, options set once, status checked after every run."""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from collections.abc import Mapping

import highspy
import numpy as np

from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.allocators.local_search import local_search
from fatigue_auction.oracle.branch_bound import EnumerationLimits, branch_and_bound, warm_up_branch_and_bound
from fatigue_auction.oracle.lagrange import SearchLimits, lagrangian_search, warm_up_lagrangian
from fatigue_auction.oracle.model import IPArrays, ip_arrays
from fatigue_auction.oracle.result import OPTIMAL, TIME_LIMIT, OracleError, OracleResult

# A HiGHS option's value, as Highs.setOptionValue takes it.
OptionValue = bool | int | float | str

# Always on: an oracle must not stop at HiGHS's default 1e-4 relative gap, and must not print.
BASE_OPTIONS: dict[str, OptionValue] = {"output_flag": False, "mip_rel_gap": 0.0, "mip_abs_gap": 0.0}

# Measured on this project's instances (bench/wdp.py; tests/test_oracle.py checks that they return the same
# optimum as HiGHS's defaults on every test instance). On small MIPs most of HiGHS's time is fixed cost:
# - threads = 1: these MIPs are far too small to gain from HiGHS's worker pool, and under CPU contention
#   (parallel episodes, a shared machine) every hand-off to a worker waits for a time slice: a two-bid
#   instance took 8 ms per run with the default pool on the loaded machine, 0.5 ms with one thread (equal
#   when the machine is idle);
# - presolve off and no feasibility-jump heuristic: ~1-4 ms less per run on 20x200 and smaller.
FAST_OPTIONS: dict[str, OptionValue] = {"threads": 1, "presolve": "off", "mip_heuristic_run_feasibility_jump": False}

# For the LP relaxation: the same reasoning, and the dual simplex (no IPM start-up); 203 us against 375 us
# with defaults per logged co-simulation round (tests/test_oracle.py checks equal LP values).
LP_OPTIONS: dict[str, OptionValue] = {"threads": 1, "presolve": "off", "solver": "simplex"}

# How far above an incumbent's welfare the LP bound may be and still certify the incumbent optimal
# (relative, with an absolute floor of the same size): far below any welfare difference that matters and
# above the LP objective's rounding on these small 0/1 models.
CERTIFY_TOL = 1e-9

# How far (relative, absolute floor of the same size) HiGHS's LP value may fall below an optimum proven by
# branch and bound before the two are called inconsistent: HiGHS's primal/dual feasibility tolerances (1e-7).
CROSS_CHECK_TOL = 1e-6

DEFAULT_SEARCH = SearchLimits()


def new_highs() -> highspy.Highs:
    """A Highs object, with the copyright banner HiGHS prints on its first construction kept off stdout."""
    _swallow_banner()
    return highspy.Highs()


@functools.cache
def _swallow_banner() -> None:
    """Construct one Highs object with stdout sent to /dev/null, once per process.

    HiGHS prints its banner on its first construction only, and the banner would corrupt ``--json`` output
    (cvxpy's own Highs objects are then silent too).
    """
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def configured_highs(options: Mapping[str, OptionValue]) -> highspy.Highs:
    h = new_highs()
    for name, value in {**BASE_OPTIONS, **options}.items():
        if h.setOptionValue(name, value) != highspy.HighsStatus.kOk:
            raise ValueError(f"HiGHS rejected option {name}={value!r}")
    return h


def highs_lp(inst: WDPInstance, arrays: IPArrays, integer: bool) -> highspy.HighsLp:
    lp = highspy.HighsLp()
    lp.num_col_ = inst.n_bids
    lp.num_row_ = arrays.n_rows
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = inst.values
    lp.col_lower_ = np.zeros(inst.n_bids)
    lp.col_upper_ = np.ones(inst.n_bids)
    lp.row_lower_ = np.full(arrays.n_rows, -highspy.kHighsInf)
    lp.row_upper_ = arrays.row_upper
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_ = inst.n_bids
    lp.a_matrix_.num_row_ = arrays.n_rows
    lp.a_matrix_.start_ = arrays.start
    lp.a_matrix_.index_ = arrays.index
    lp.a_matrix_.value_ = arrays.value
    if integer:
        lp.integrality_ = [highspy.HighsVarType.kInteger] * inst.n_bids
    return lp


class HighsOracle:
    """Solve winner determination exactly with HiGHS, reusing one solver object across instances.

    ``time_limit`` (seconds) bounds each solve; when it expires the result carries status ``time_limit``,
    the best incumbent (if any) and HiGHS's dual bound. ``options`` replaces :data:`FAST_OPTIONS` (pass
    ``{}`` for HiGHS's defaults); :data:`BASE_OPTIONS` always apply. Options are set once, here: changing
    some of them after a first run is unsafe in HiGHS.

    ``warm_start``: unless a start is passed to :meth:`solve`, hand HiGHS the local-search allocation as its
    first incumbent (its time is included in ``ms``). It only prunes the search: optimality is still proven
    by HiGHS. Measured on co-simulation-shaped rounds: median 2.8 ms without, 1.6 ms with (bench/wdp.py).

    ``search``: :meth:`check` proves an instance that no bound closed by the Lagrangian search
    (:mod:`oracle.lagrange`), HiGHS's MIP only solving what runs out of its budget (:class:`SearchLimits`);
    None: today's route before it, ``enumeration`` then says which instances the compiled branch and bound
    (:mod:`oracle.branch_bound`) proves rather than HiGHS's MIP (``EnumerationLimits(max_bids=0)`` turns it
    off). ``enumeration.tie_tol`` > 0 says that ties matter (the exact method allocates the winners): the earlier
    route then lets HiGHS's MIP choose among allocations within it of the optimum, the search applies its tie
    rule with ``search.tie_tol``; 0: any optimum will do.

    ``lp_bound``: whether :meth:`check` solves the LP relaxation (HiGHS's simplex) on every round, as the first
    certificate and for the value it returns; without it the Lagrangian bound is the first certificate and
    :meth:`check` returns NaN for the LP. On the shift's rounds the LP is most of what the check costs (its model
    changes shape nearly every round, so it is rebuilt: 0.5 ms at the median round, 5 ms at the 99th
    percentile), and it proves little there (17 % above the optimum at the median round that needs a search).
    """

    def __init__(
        self,
        time_limit: float | None = None,
        options: Mapping[str, OptionValue] | None = None,
        warm_start: bool = True,
        enumeration: EnumerationLimits = EnumerationLimits(),
        search: SearchLimits | None = DEFAULT_SEARCH,
        lp_bound: bool = True,
    ):
        if time_limit is not None and not time_limit > 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {time_limit!r}")
        self.time_limit = time_limit
        opts = dict(FAST_OPTIONS if options is None else options)
        if time_limit is not None:
            opts["time_limit"] = float(time_limit)
        self.options = {**BASE_OPTIONS, **opts}
        self.warm_start = warm_start
        self.enumeration = enumeration
        self.search = search
        self.solve_lp = lp_bound
        if search is not None:
            warm_up_lagrangian()
        elif enumeration.max_bids:
            warm_up_branch_and_bound()
        self._mip = configured_highs(opts)
        self._lp: ReusedLP | None = None

    def solve(self, inst: WDPInstance, start: np.ndarray | None = None, arrays: IPArrays | None = None) -> OracleResult:
        """The optimum of ``inst``; ``start`` (winning bid indices, e.g. a greedy's) warm-starts the search;
        ``arrays`` are the model's constraint arrays when the caller built them already."""
        t0 = time.perf_counter()
        if inst.n_bids == 0:
            return OracleResult(np.zeros(0, np.int64), 0.0, OPTIMAL, 0.0, (time.perf_counter() - t0) * 1e3)
        if start is None and self.warm_start:
            start = local_search(inst).winners
        h = self._mip
        run = _run(h, highs_lp(inst, ip_arrays(inst) if arrays is None else arrays, integer=True), start)
        status = h.getModelStatus()
        info = h.getInfo()
        has_primal = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible
        if status == highspy.HighsModelStatus.kOptimal and has_primal:
            label = OPTIMAL
        elif status == highspy.HighsModelStatus.kTimeLimit:
            label = TIME_LIMIT
        else:
            raise OracleError(f"HiGHS ended with run status {run}, model status {h.modelStatusToString(status)}")
        if has_primal:
            winners = np.flatnonzero(np.asarray(h.getSolution().col_value) > 0.5)
            objective = _checked_welfare(inst, winners, info.objective_function_value)
        else:
            winners, objective = np.zeros(0, np.int64), math.nan
        bound = float(info.mip_dual_bound)
        if label == OPTIMAL and not math.isfinite(bound):
            bound = objective
        return OracleResult(winners, objective, label, bound, (time.perf_counter() - t0) * 1e3)

    def check(self, inst: WDPInstance, incumbent: np.ndarray) -> tuple[OracleResult, float]:
        """The optimum of ``inst`` and its LP bound, given a feasible allocation ``incumbent`` (bid indices,
        e.g. the best greedy's winners).

        When every bid wins, that is optimal (all values are positive) and no solver runs (``certificate``
        "all bids"). Otherwise HiGHS solves the LP relaxation (unless ``lp_bound`` is off). When it is no better
        than the incumbent's welfare (within :data:`CERTIFY_TOL`), the incumbent is optimal, since optimum <= LP
        <= welfare <= optimum (``certificate`` "lp"). Otherwise the Lagrangian search (``search``) proves the
        optimum: by its root bound ("lagrangian": the incumbent, or with ties the allocation of the tie rule)
        or by the finished search ("search"); the LP value, when solved, must not be below it (a cross-check
        between two independent solvers). A search that spends its budget (``search.max_work`` bid visits, or
        ``search.max_nodes``) hands the instance to HiGHS's MIP, warm-started from the best allocation it found
        ("mip"; with ties, HiGHS's choice among them). With ``search`` None: the compiled branch and
        bound proves a small instance ("enumeration"), HiGHS's MIP a larger one or a small one whose optimum is
        tied with another allocation (see :class:`EnumerationLimits`).

        Ties (``enumeration.tie_tol`` > 0, the exact method's): an incumbent proven optimal by a bound (the LP's
        or the Lagrangian's) is kept; an optimum that the search had to find is, among the allocations worth
        within ``search.tie_tol`` (1e-9, relative) of it, the one with the lexicographically greatest winner
        indicator vector (see :mod:`oracle.lagrange`).

        Each certificate holds for coalition bids as it stands: the incumbent's feasibility is checked against
        every agent's capacity over the bids naming it, the LP has the model's capacity rows (a coalition bid in
        the row of each of its agents), and both searches charge a coalition bid to all of its agents.
        """
        t0 = time.perf_counter()
        incumbent = np.asarray(incumbent, dtype=np.int64)
        if not inst.is_feasible(incumbent):
            raise OracleError(f"incumbent is infeasible: {'; '.join(inst.violations(incumbent))}")
        if inst.n_bids == 0:
            return OracleResult(incumbent, 0.0, OPTIMAL, 0.0, 0.0, "lp"), 0.0
        welfare = inst.welfare(incumbent)
        if incumbent.size == inst.n_bids:
            # Every bid wins: nothing can be added, so this is optimal, and its welfare is the LP's value too.
            return OracleResult(
                incumbent, welfare, OPTIMAL, welfare, (time.perf_counter() - t0) * 1e3, "all bids"
            ), welfare
        lp = math.nan
        if self.solve_lp or self.search is None:
            lp = self.lp_bound(inst)
            if lp <= welfare + CERTIFY_TOL * max(1.0, abs(welfare)):
                return OracleResult(incumbent, welfare, OPTIMAL, lp, (time.perf_counter() - t0) * 1e3, "lp"), lp
        start = incumbent
        if self.search is not None:
            tie_tol = self.search.tie_tol if self.enumeration.tie_tol > 0 else 0.0
            found = lagrangian_search(inst, incumbent, self.search.max_nodes, tie_tol, self.search.max_work)
            if found.complete:
                objective = _cross_checked(inst, found.winners, welfare, lp, tie_tol=tie_tol)
                bound = found.bound if found.certificate == "lagrangian" else objective
                return OracleResult(
                    found.winners,
                    objective,
                    OPTIMAL,
                    max(objective, min(bound, lp)) if math.isfinite(lp) else max(objective, bound),
                    (time.perf_counter() - t0) * 1e3,
                    found.certificate,
                ), lp
            start = found.winners
        elif inst.n_bids <= self.enumeration.max_bids:
            found_bb = branch_and_bound(inst, incumbent, self.enumeration.max_nodes, self.enumeration.tie_tol)
            if found_bb.complete and not found_bb.tied:
                objective = _cross_checked(inst, found_bb.winners, welfare, lp)
                return OracleResult(
                    found_bb.winners, objective, OPTIMAL, objective, (time.perf_counter() - t0) * 1e3, "enumeration"
                ), lp
        result = self.solve(inst, start=start)
        return OracleResult(
            result.winners,
            result.objective,
            result.status,
            min(result.dual_bound, lp) if math.isfinite(lp) else result.dual_bound,
            (time.perf_counter() - t0) * 1e3,
        ), lp

    def lp_bound(self, inst: WDPInstance) -> float:
        """Optimal value of the LP relaxation: an upper bound on the optimum."""
        if inst.n_bids == 0:
            return 0.0
        if self._lp is None:
            self._lp = ReusedLP()
        return self._lp.value(inst)


def _cross_checked(
    inst: WDPInstance, winners: np.ndarray, incumbent_welfare: float, lp: float, tie_tol: float = 0.0
) -> float:
    """Welfare of a search's winners, after checking them against the incumbent (less ``tie_tol``, relative:
    the tie rule may choose a tied allocation a little below it) and HiGHS's LP (when it was solved)."""
    if not inst.is_feasible(winners):
        raise OracleError(f"branch and bound returned an infeasible allocation: {'; '.join(inst.violations(winners))}")
    objective = inst.welfare(winners)
    if objective < incumbent_welfare - tie_tol * max(1.0, abs(incumbent_welfare)):
        raise OracleError(
            f"branch and bound's optimum {objective} is below the incumbent's welfare {incumbent_welfare}"
        )
    if lp < objective - CROSS_CHECK_TOL * max(1.0, abs(objective)):
        raise OracleError(f"HiGHS's LP relaxation {lp} is below the optimum {objective} proven by branch and bound")
    return objective


class ReusedLP:
    """The LP relaxation in one Highs object kept across calls.

    While consecutive instances share their structure (bids' agents and bundles, xor groups, which durations
    are positive: 95 % of the co-simulation's rounds), the model stays loaded and only its costs, capacity
    bounds and duration coefficients change; HiGHS then starts from the previous optimal basis. That halves
    the LP's cost per round against building and passing a new model. The kept model has a capacity row for
    every agent with a positive duration (see :func:`oracle.model.ip_arrays`), which leaves the LP's value
    unchanged (tests/test_oracle.py compares it with a fresh model's on sequences of rounds).
    """

    # The kept model's update arrays, set when a model is passed (read only while _structure matches).
    _n_cols: int
    _cols: np.ndarray
    _n_cap: int
    _cap_agents: np.ndarray
    _cap_rows: np.ndarray
    _cap_lower: np.ndarray
    _coeff_cols: np.ndarray
    _coeff: list[tuple[int, int]]
    _durations: np.ndarray

    def __init__(self) -> None:
        self.h = configured_highs(LP_OPTIONS)
        self._structure: tuple | None = None
        self.models_passed = 0  # how often a new model was built (the rest were updates)

    def value(self, inst: WDPInstance) -> float:
        h = self.h
        structure = _structure(inst)
        if structure == self._structure:
            h.changeColsCost(self._n_cols, self._cols, inst.values)
            if self._n_cap:
                # highspy 1.16's stubs leave out changeRowsBounds, which its binding has.
                h.changeRowsBounds(  # type: ignore[attr-defined]
                    self._n_cap, self._cap_rows, self._cap_lower, inst.capacities[self._cap_agents]
                )
            # Only the durations that changed (a quarter of them from one co-simulation round to the next):
            # each changeCoeff costs microseconds.
            durations = inst.durations[self._coeff_cols]
            changed = np.flatnonzero(durations != self._durations).tolist()
            if changed:
                change, coeff = h.changeCoeff, self._coeff
                for k, duration in zip(changed, durations[changed].tolist(), strict=True):
                    change(*coeff[k], duration)
                self._durations = durations
            if h.run() != highspy.HighsStatus.kError and h.getModelStatus() == highspy.HighsModelStatus.kOptimal:
                return h.getObjectiveValue()
            # Anything unexpected: solve this instance again from a freshly passed model.
        self._structure = None
        self.models_passed += 1
        arrays = ip_arrays(inst, all_capacity_rows=True)
        _run(h, highs_lp(inst, arrays, integer=False), None)
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            raise OracleError(f"LP relaxation ended with model status {h.modelStatusToString(h.getModelStatus())}")
        agents = arrays.capacity_agents
        self._n_cols, self._cols = inst.n_bids, np.arange(inst.n_bids, dtype=np.int32)
        self._n_cap, self._cap_agents = agents.size, agents
        self._cap_rows = (arrays.capacity_row0 + np.arange(agents.size)).astype(np.int32)
        self._cap_lower = np.full(agents.size, -highspy.kHighsInf)
        # The capacity rows' coefficients (row, bid): every bid with a positive duration, in the row of each agent
        # it names (a coalition bid has one per agent).
        if inst.has_coalitions:
            bid_of = np.repeat(np.arange(inst.n_bids), np.diff(inst.bid_agent_ptr))
            positive = np.flatnonzero(inst.durations[bid_of] > 0)
            self._coeff_cols, named = bid_of[positive], inst.bid_agents[positive]
        else:
            self._coeff_cols = np.flatnonzero(inst.durations > 0)
            named = inst.bid_agent[self._coeff_cols]
        rows = arrays.capacity_row0 + np.searchsorted(agents, named)
        self._coeff = list(zip(rows.tolist(), self._coeff_cols.tolist(), strict=True))
        self._durations = inst.durations[self._coeff_cols]
        self._structure = structure
        return h.getObjectiveValue()


def _structure(inst: WDPInstance) -> tuple:
    """What the LP's rows and matrix pattern depend on (not values, durations or capacities)."""
    coalitions = (inst.bid_agent_ptr.tobytes(), inst.bid_agents.tobytes()) if inst.has_coalitions else None
    return (
        inst.n_tasks,
        inst.n_agents,
        inst.bid_agent.tobytes(),
        inst.bid_ptr.tobytes(),
        inst.bid_tasks.tobytes(),
        inst.xor_group.tobytes(),
        (inst.durations > 0).tobytes(),
        coalitions,
    )


def _run(h: highspy.Highs, lp: highspy.HighsLp, start: np.ndarray | None) -> highspy.HighsStatus:
    if h.passModel(lp) == highspy.HighsStatus.kError:
        raise OracleError("HiGHS rejected the model")
    sol = None
    if start is not None:
        sol = highspy.HighsSolution()
        x = np.zeros(lp.num_col_)
        x[np.asarray(start, dtype=np.int64)] = 1.0
        sol.col_value = x
        h.setSolution(sol)
    run = h.run()
    if run == highspy.HighsStatus.kError:
        # HiGHS has one worker pool per process, sized by the first run; a later run asking for another
        # "threads" value fails. Solves here are sequential, so resizing the pool between them is safe.
        highspy.Highs.resetGlobalScheduler(True)
        h.passModel(lp)
        if sol is not None:
            h.setSolution(sol)
        run = h.run()
        if run == highspy.HighsStatus.kError:
            raise OracleError("HiGHS run failed (status kError)")
    return run


def _checked_welfare(inst: WDPInstance, winners: np.ndarray, reported: float) -> float:
    """Welfare of the solver's winners, after checking they are feasible and match its objective."""
    if not inst.is_feasible(winners):
        raise OracleError(f"HiGHS returned an infeasible allocation: {'; '.join(inst.violations(winners))}")
    welfare = inst.welfare(winners)
    if abs(welfare - reported) > 1e-6 * max(1.0, abs(welfare)):
        raise OracleError(f"HiGHS objective {reported} disagrees with the winners' welfare {welfare}")
    return welfare


def lp_bound(inst: WDPInstance) -> float:
    """LP-relaxation value of ``inst`` (>= the optimum), from a module-wide solver."""
    return _default_oracle().lp_bound(inst)


@functools.cache
def _default_oracle() -> HighsOracle:
    return HighsOracle()
