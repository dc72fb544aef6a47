"""A Model Exchange fatigue FMU behind the unit interface: fmpy's integrators stand in for doStep.

Many fatigue models exported from Modelica or Simulink tools are Model Exchange FMUs: they give derivatives, and
the importer integrates. :class:`ExchangeUnit` is :class:`~fatigue_auction.fmus.unit.FatigueUnit` (same set-up,
outputs, snapshots, look-ahead and error rules) with one difference: a step from t over h integrates the FMU's
states with fmpy's CVode (BDF, for stiff models such as 3CC-r) or forward Euler (for non-stiff ones), the
solver's step bounded by h and restarted at every communication point, where the inputs may jump. An input that
is not continuous is set in event mode, as the standard asks. The project's FMUs run this way with
``--fmi-interface me`` (``tests/fmus/test_exchange.py`` compares the trajectories with their Co-Simulation).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from typing import Any, ClassVar, Literal

from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.unit import FatigueUnit

__all__ = ["SOLVERS", "ExchangeUnit"]

SOLVERS = ("cvode", "euler")
Solver = Literal["cvode", "euler"]
DEFAULT_TOLERANCE = 1e-8  # CVode's relative tolerance (absolute: times each state's nominal value)
EULER_STEP = 0.01  # s, forward Euler's step when no max_step is given (bounded by h in any case)
MAX_EVENT_ITERATIONS = 100
_ERROR = 3


class _NoInputs:
    """fmpy's solvers apply input signals at root finding; the unit sets its inputs itself."""

    def apply(self, time: float, **_: Any) -> None:
        pass


class ExchangeUnit(FatigueUnit):
    """A fatigue unit over an FMU's Model Exchange interface (FMI 2.0 or 3.0).

    ``solver`` is ``"cvode"`` (default) or ``"euler"``; ``tolerance`` is CVode's relative tolerance;
    ``max_step`` caps the solver's step below the communication step (forward Euler's step, 0.01 s by default).
    The other arguments are :class:`FatigueUnit`'s.
    """

    interface = "me"
    _CLASSES: ClassVar[dict[int, type]] = {2: FMU2Model, 3: FMU3Model}

    def __init__(
        self,
        *args: Any,
        solver: Solver = "cvode",
        tolerance: float = DEFAULT_TOLERANCE,
        max_step: float | None = None,
        **options: Any,
    ):
        if solver not in SOLVERS:
            raise ValueError(f"Model Exchange solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        if not tolerance > 0 or (max_step is not None and not max_step > 0):
            raise ValueError(f"tolerance and max_step must be > 0, got {tolerance!r} and {max_step!r}")
        self.solver, self.tolerance, self.max_step = solver, tolerance, max_step
        self._solver: Any = None
        super().__init__(*args, **options)

    # --- set-up ---------------------------------------------------------------------------------------

    def _after_initialization(self) -> None:
        md = self._checked.model_description
        self._nx, self._nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self._completed_step = bool(getattr(md.modelExchange, "needsCompletedIntegratorStep", False))
        self._guard("leaving initialisation (event iteration)", self._settle)
        self._solver_h = math.nan
        if self._nx:
            self._solver = self._guard("creating the solver", self._make_solver)

    def _make_solver(self) -> Any:
        fmu, fmi2 = self._fmu, self.fmi == 2
        args = dict(
            nx=self._nx,
            nz=self._nz,
            get_x=fmu.getContinuousStates,
            set_x=fmu.setContinuousStates,
            get_dx=fmu.getDerivatives if fmi2 else fmu.getContinuousStateDerivatives,
            get_z=fmu.getEventIndicators,
            input=_NoInputs(),
        )
        if self.solver == "euler":
            from fmpy.simulation import ForwardEuler

            return ForwardEuler(**args)
        from fmpy.sundials import CVodeSolver

        return CVodeSolver(
            get_nominals=fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime,
            startTime=self.time,
            relativeTolerance=self.tolerance,
            **args,
        )

    def _settle(self) -> None:
        """Iterate the discrete states to a fixed point, then enter continuous-time mode."""
        update = self._fmu.newDiscreteStates if self.fmi == 2 else self._fmu.updateDiscreteStates
        for _ in range(MAX_EVENT_ITERATIONS):
            needed, terminate, *_ = update()
            if terminate:
                raise FatigueFMUError(
                    self.path, "the FMU asked to terminate during an event", time=self.time, fmu_log=self._fmu_log
                )
            if not needed:
                break
        else:
            raise FatigueFMUError(
                self.path,
                f"event iteration did not settle in {MAX_EVENT_ITERATIONS} passes",
                time=self.time,
                fmu_log=self._fmu_log,
            )
        self._fmu.enterContinuousTimeMode()

    def _bind_hot_path(self) -> None:
        super()._bind_hot_path()
        # The base class calls these with doStep's and the setters' C arguments: same signatures here.
        self._do_step_c = self._integrate
        if self._vars[self.variable_map.load].variability != "continuous":
            self._set_float = self._in_event_mode(self._set_float)
        self._set_bool = self._in_event_mode(self._set_bool)

    # --- stepping -------------------------------------------------------------------------------------

    def _in_event_mode(self, setter: Callable[..., int]) -> Callable[..., int]:
        """``setter`` wrapped in event mode: a discrete input may change only there."""

        def set_in_event_mode(*args: Any) -> int:
            try:
                self._fmu.enterEventMode()
                status = setter(*args)
                self._settle()
            except Exception as exc:  # fmpy raises for an error status; the caller reports a status
                self._fmu_log.append(f"setting a discrete input in event mode: {exc}")
                return _ERROR
            return status

        return set_in_event_mode

    def _integrate(self, component: Any, t_arg: ctypes.c_double, h_arg: ctypes.c_double, *_: Any) -> int:
        """doStep's stand-in: integrate the states from t over h with the inputs held; an FMI status."""
        t0, h = t_arg.value, h_arg.value
        t1 = t0 + h
        try:
            self._fmu.setTime(t0)
            if self._solver is not None and h > 0.0:
                self._advance(t0, t1, h)
            self._fmu.setTime(t1)
            if self._completed_step:
                self._fmu.completedIntegratorStep()
        except Exception as exc:  # a solver failure or an FMU error status, reported as doStep's would be
            self._fmu_log.append(f"integrating from t = {t0:g} s over {h:g} s: {exc}")
            return _ERROR
        return 0

    def _advance(self, t0: float, t1: float, h: float) -> None:
        if self.solver == "euler":
            n = max(1, math.ceil(h / min(h, self.max_step or EULER_STEP) - 1e-9))
            for k in range(n):
                self._solver.step(t0 + k * h / n, t0 + (k + 1) * h / n)
            return
        from fmpy.sundials import CVodeSetMaxStep

        bound = min(h, self.max_step or h)
        if bound != self._solver_h:
            CVodeSetMaxStep(self._solver.cvode_mem, bound)
            self._solver_h = bound
        self._solver.reset(t0)  # from the FMU's states (a restored snapshot, a jump of the inputs)
        t = t0
        while t < t1 and not math.isclose(t, t1, rel_tol=1e-12, abs_tol=1e-12):
            state_event, _, t = self._solver.step(t, t1)
            if state_event:  # an event indicator crossed zero at t: the FMU updates in event mode, as fmpy does
                self._fmu.setTime(t)
                self._fmu.enterEventMode()
                self._settle()
                self._solver.reset(t)
        if not math.isfinite(t):
            raise RuntimeError("the solver returned a non-finite time")
