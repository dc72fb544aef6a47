"""One fatigue FMU instance behind a small, fast interface (FMI 2.0 and 3.0 Co-Simulation alike; the Model
Exchange unit in ``fmus.exchange`` is this class with an integrator in place of doStep).

The co-simulation master steps one :class:`FatigueUnit` per body region and human ~25,000 times an
episode and asks :meth:`FatigueUnit.predict` for the fatigue at the end of candidate bundles several times a
cycle, so the hot path avoids fmpy's per-call wrappers: value references are resolved once by name, the
ctypes argument objects are preallocated, and the FMU's C functions are called directly. fmpy's slave
classes still own loading, instantiation, initialisation and clean-up.

Errors are :class:`~fatigue_auction.fmus.interface.FatigueFMUError` (see there). The same interface in a child
process is ``fmus.isolated``; ``fmus.runtime.open_fatigue_unit`` chooses between the two.
"""

from __future__ import annotations

import ctypes
import logging
import math
import re
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import defaultCallbacks as _fmi2_default_callbacks
from fmpy.fmi3 import FMU3Slave

from fatigue_auction.fmus.checks import DEFAULT_MAX_BYTES, FMUCheckError, Interface, VariableMap, checked_fmu
from fatigue_auction.fmus.findings import Finding, finding
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.parameters import ParameterError, Setting, checked_parameters

__all__ = ["FatigueUnit", "Snapshot"]

log = logging.getLogger(__name__)

_OK_OR_WARNING = 1  # fmi2OK/fmi3OK = 0, Warning = 1; anything above stops the episode
_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
_FLOAT = ("Real", "Float64")
# What an FMU's warning says when it drops a value it was given ("F set but ignored", "has no effect", ...).
_IGNORED = re.compile(
    r"\b(ignor\w*|unused|not used|no effect|not applied|overrid\w*|overwrit\w*|disregard\w*)\b", re.IGNORECASE
)


@dataclass(eq=False)
class Snapshot:
    """A saved FMU state and the wrapper state that goes with it; pass it to :meth:`FatigueUnit.restore`."""

    state: ctypes.c_void_p
    time: float
    fatigue: float
    load: float
    rest: bool
    owner: int


def _mention(name: str) -> re.Pattern[str]:
    """``name`` as a whole word of a message (not part of a longer name, an index or a dotted path)."""
    return re.compile(rf"(?<![\w.\[]){re.escape(name)}(?![\w\[])")


class FatigueUnit:
    """Owns one Co-Simulation FMU instance that maps a load input to a fatigue output.

    ``variable_map`` names the FMU's load input, fatigue output and optional rest flag (a mapping with
    keys ``load``, ``fatigue``, ``rest``, a :class:`VariableMap`, or the ``load=..,fatigue=..`` text);
    the default fits the project's FMUs (``TL``, ``fatigue``, ``rest``). ``parameters`` are set by name
    before initialisation; an enumeration takes its item name (``{"region": "shoulder"}``) or its value.
    ``strict`` refuses an FMU with advisory findings too; those of an accepted FMU are in ``advisories``.
    """

    interface: Interface = "cs"
    _CLASSES: ClassVar[dict[int, type]] = {2: FMU2Slave, 3: FMU3Slave}

    def __init__(
        self,
        path: str | Path,
        variable_map: VariableMap | Mapping[str, str] | str | None = None,
        parameters: Mapping[str, Any] | None = None,
        name: str = "fatigue",
        *,
        start_time: float = 0.0,
        max_bytes: int = DEFAULT_MAX_BYTES,
        strict: bool = False,
    ):
        self.path = Path(path)
        self.name = name
        self.time = float(start_time)
        self.fatigue = math.nan
        self._fmu: Any = None
        self._snapshots: list[Snapshot] = []
        self._fmu_log: deque[str] = deque(maxlen=8)
        self._setup_warnings: list[str] | None = None  # the FMU's warnings while it is set up (then None)
        try:
            self._checked = checked_fmu(self.path, variable_map, max_bytes, interface=self.interface, strict=strict)
            self._open(parameters or {}, strict)
        except BaseException:
            self.close()
            raise

    # --- life cycle -----------------------------------------------------------------------------------

    def _open(self, parameters: Mapping[str, Any], strict: bool = False) -> None:
        checked = self._checked
        md = checked.model_description
        self.fmi = checked.fmi_major
        self.variable_map = checked.variable_map
        self.can_save_state = checked.can_save_state
        self.advisories: tuple[Finding, ...] = checked.advisories
        self._vars = {v.name: v for v in md.modelVariables}
        self._setup_warnings = []
        common = dict(
            guid=md.guid,
            unzipDirectory=str(checked.unzipdir),
            modelIdentifier=checked.kind.modelIdentifier,
            instanceName=self.name,
        )
        # fmpy binds every function of the interface here: a missing one raises (an AttributeError).
        self._fmu = self._guard("loading the binary", lambda: self._CLASSES[self.fmi](**common))
        if self.fmi == 2:
            self._callbacks = fmi2CallbackFunctions()
            self._logger_ref = fmi2CallbackLoggerTYPE(self._log_fmi2)
            self._callbacks.logger = self._logger_ref
            self._callbacks.allocateMemory = _fmi2_default_callbacks.allocateMemory
            self._callbacks.freeMemory = _fmi2_default_callbacks.freeMemory
            self._guard("fmi2Instantiate", lambda: self._fmu.instantiate(callbacks=self._callbacks))
            self._guard("fmi2SetupExperiment", lambda: self._fmu.setupExperiment(startTime=self.time))
            settings = self._set_parameters(parameters)
            self._guard("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        else:
            self._guard("fmi3Instantiate", lambda: self._fmu.instantiate(logMessage=self._log_fmi3))
            settings = self._set_parameters(parameters)
            self._guard("fmi3EnterInitializationMode", lambda: self._fmu.enterInitializationMode(startTime=self.time))
        status = self._guard("ExitInitializationMode", self._fmu.exitInitializationMode)
        said = self._check_setup(settings, status)
        if strict and said:  # as the checks refuse advisory findings under --strict
            raise FMUCheckError(self.path, said)
        self.advisories += said
        self._after_initialization()
        self._bind_hot_path()
        self.fatigue = self._read_fatigue()

    def _after_initialization(self) -> None:
        """What the interface needs between initialisation and the first step (nothing for Co-Simulation)."""

    def close(self) -> None:
        """Terminate and free the instance (idempotent); the unit is unusable afterwards."""
        fmu, self._fmu = self._fmu, None
        if fmu is not None and getattr(fmu, "component", None):
            try:
                for snap in self._snapshots:
                    self._free_state(fmu, snap.state)
                predict_state = getattr(self, "_predict_state", None)  # (none if it failed before binding)
                if predict_state is not None:
                    self._free_state(fmu, predict_state)
                fmu.terminate()
            except Exception as exc:  # an FMU failing to terminate must not hide the original error
                log.warning("%s: terminate failed: %s", self.path, exc)
            finally:
                fmu.freeInstance()
        self._snapshots = []

    def __enter__(self) -> FatigueUnit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the hot path ---------------------------------------------------------------------------------

    def set_load(self, tl: float, rest: bool | None = None) -> None:
        """Target load for the next steps; ``rest`` True means the human rests (load sent as 0 if the FMU
        has no rest input), None or False lets the FMU decide from the load."""
        if not (0.0 <= tl <= 1.0):
            raise FatigueFMUError(
                self.path, "load outside [0, 1]", variable=self.variable_map.load, time=self.time, value=tl
            )
        rest = bool(rest)
        if rest and self._rest_val is None:
            tl = 0.0
        if tl != self._load_val[0]:
            self._load_val[0] = tl
            self._dirty = True
        if self._rest_val is not None and rest != bool(self._rest_val[0]):
            self._rest_val[0] = rest
            self._dirty = True

    def step(self, h: float) -> float:
        """Advance by ``h`` seconds with the current load; returns (and stores) the fatigue."""
        if self._dirty:
            self._push_inputs()
        before = self.fatigue
        self._do_step(self.time, h)
        self.time += h
        f = self._read_fatigue()
        if not self.can_save_state:
            self._observe(before, f, h)
        self.fatigue = f
        return f

    def _bind_hot_path(self) -> None:
        dll, vmap = self._fmu.dll, self.variable_map
        # dll[name] gives a fresh function object without argtypes: ctypes then passes the preallocated
        # argument objects as they are, the cheapest call ctypes offers.
        self._c = ctypes.c_void_p(self._fmu.component)
        self._t_arg, self._h_arg = ctypes.c_double(), ctypes.c_double()
        self._load_vr = (ctypes.c_uint * 1)(self._vars[vmap.load].valueReference)
        self._load_val = (ctypes.c_double * 1)(math.nan)
        self._fatigue_vr = (ctypes.c_uint * 1)(self._vars[vmap.fatigue].valueReference)
        self._fatigue_val = (ctypes.c_double * 1)()
        self._one = ctypes.c_size_t(1)
        self._rest_vr = self._rest_val = None
        prefix = f"fmi{self.fmi}"
        float_name = "Real" if self.fmi == 2 else "Float64"
        self._set_float = dll[f"{prefix}Set{float_name}"]
        self._get_float = dll[f"{prefix}Get{float_name}"]
        self._set_bool = dll[f"{prefix}SetBoolean"]
        self._do_step_c = dll[f"{prefix}DoStep"]
        self._get_state_c = dll[f"{prefix}GetFMU{'s' if self.fmi == 2 else 'S'}tate"]
        self._set_state_c = dll[f"{prefix}SetFMU{'s' if self.fmi == 2 else 'S'}tate"]
        if vmap.rest:
            self._rest_vr = (ctypes.c_uint * 1)(self._vars[vmap.rest].valueReference)
            self._rest_val = ((ctypes.c_int if self.fmi == 2 else ctypes.c_bool) * 1)(False)
        if self.fmi == 2:
            self._no_set_prior: ctypes.c_int | ctypes.c_bool = ctypes.c_int(0)
            self._step_args: tuple = ()
        else:
            self._no_set_prior = ctypes.c_bool(False)
            self._event, self._terminate, self._early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
            self._last_time = ctypes.c_double()
            self._step_args = (
                ctypes.pointer(self._event),
                ctypes.pointer(self._terminate),
                ctypes.pointer(self._early),
                ctypes.pointer(self._last_time),
            )
        self._bind_outputs()
        self._n1 = self._n_values()  # the trailing count argument of FMI 3 calls on one value (none in FMI 2)
        self._predict_state: ctypes.c_void_p | None = None
        # The FMU's start value is unknown to us: push the first load whatever it is.
        self._load_val[0] = self._start(vmap.load, 0.0)
        if self._rest_val is not None:
            self._rest_val[0] = False
        self._dirty = True
        self._sum_work_df = self._sum_work_load_s = self._sum_rest_df = self._sum_rest_s = 0.0
        self._extrapolation_logged = False

    def _push_inputs(self) -> None:
        status = self._set_float(self._c, self._load_vr, self._one, self._load_val, *self._n_values())
        if status > _OK_OR_WARNING:
            self._status_error(
                f"fmi{self.fmi}Set{'Real' if self.fmi == 2 else 'Float64'}",
                status,
                self.variable_map.load,
                self._load_val[0],
            )
        if self._rest_val is not None:
            status = self._set_bool(self._c, self._rest_vr, self._one, self._rest_val, *self._n_values())
            if status > _OK_OR_WARNING:
                self._status_error(f"fmi{self.fmi}SetBoolean", status, self.variable_map.rest, bool(self._rest_val[0]))
        self._dirty = False

    def _n_values(self, n: int = 1) -> tuple:
        """FMI 3 getters and setters take the number of values as well."""
        if self.fmi == 2:
            return ()
        return (self._one,) if n == 1 else (ctypes.c_size_t(n),)

    def _do_step(self, t: float, h: float) -> None:
        self._t_arg.value = t
        self._h_arg.value = h
        status = self._do_step_c(self._c, self._t_arg, self._h_arg, self._no_set_prior, *self._step_args)
        if status > _OK_OR_WARNING or (self.fmi == 3 and (self._terminate.value or self._early.value)):
            self._step_failed(status, t, h)

    def _step_failed(self, status: int, t: float, h: float) -> None:
        """Raise for a failed doStep from ``t`` over ``h`` (an error status, or an FMI 3 FMU ending it early)."""
        if status > _OK_OR_WARNING:
            self._status_error(f"fmi{self.fmi}DoStep", status, self.variable_map.load, self._load_val[0], t, h)
        raise FatigueFMUError(
            self.path,
            "FMU ended the step early or asked to terminate",
            time=t,
            variable=self.variable_map.load,
            value=self._load_val[0],
            fmu_log=self._fmu_log,
        )

    def _read_fatigue(self) -> float:
        status = self._get_float(self._c, self._fatigue_vr, self._one, self._fatigue_val, *self._n_values())
        return self._checked_fatigue(status, self._fatigue_val[0])

    def _checked_fatigue(self, status: int, f: float) -> float:
        """The fatigue read with ``status``, or the error of a failed read or of a value outside [0, 1] (the
        span stepper of ``fmus.span`` reports its reads through this too)."""
        if status > _OK_OR_WARNING:
            self._status_error(
                f"fmi{self.fmi}Get{'Real' if self.fmi == 2 else 'Float64'}", status, self.variable_map.fatigue, None
            )
        if not (0.0 <= f <= 1.0):  # NaN fails too
            raise FatigueFMUError(
                self.path,
                "fatigue output is NaN or outside [0, 1]",
                variable=self.variable_map.fatigue,
                time=self.time,
                value=f,
                fmu_log=self._fmu_log,
            )
        return f

    def _status_error(
        self,
        function: str,
        status: int,
        variable: str | None,
        value: Any,
        t: float | None = None,
        h: float | None = None,
    ) -> None:
        what = f"{function} returned {_STATUS.get(status, status)}" + (f" for a step of {h:g} s" if h else "")
        raise FatigueFMUError(
            self.path, what, variable=variable, time=self.time if t is None else t, value=value, fmu_log=self._fmu_log
        )

    # --- outputs, state and look-ahead -----------------------------------------------------------------

    def outputs(self) -> dict[str, float]:
        """Every output of the FMU by name (Booleans and integers as floats)."""
        out: dict[str, float] = {}
        for getter, names, vrs, values in self._output_groups:
            if names:
                status = getter(self._c, vrs, ctypes.c_size_t(len(names)), values, *self._n_values(len(names)))
                if status > _OK_OR_WARNING:
                    self._status_error("reading outputs", status, ",".join(names), None)
                out.update(zip(names, map(float, values), strict=True))
        return out

    def values(self, names: Sequence[str]) -> dict[str, float]:
        """The current values of the named Float variables, of any causality (e.g. the 3CC-r FMU's calculated
        parameters ``F_effective``, ``R_effective``, ``r_effective``, which the certified fatigue bound uses)."""
        missing = [n for n in names if n not in self._vars or self._vars[n].type not in _FLOAT]
        if missing:
            raise FatigueFMUError(self.path, f"no Float variable(s) {', '.join(map(repr, missing))}", time=self.time)
        vrs = (ctypes.c_uint * len(names))(*(self._vars[n].valueReference for n in names))
        values = (ctypes.c_double * len(names))()
        status = self._get_float(self._c, vrs, ctypes.c_size_t(len(names)), values, *self._n_values(len(names)))
        if status > _OK_OR_WARNING:
            self._status_error("reading values", status, ",".join(names), None)
        return dict(zip(names, map(float, values), strict=True))

    def _bind_outputs(self) -> None:
        # Float, Boolean and (FMI 2) Integer/Enumeration outputs, read with one raw call per type.
        dll, fmi2 = self._fmu.dll, self.fmi == 2
        kinds = [
            (_FLOAT, f"fmi{self.fmi}Get{'Real' if fmi2 else 'Float64'}", ctypes.c_double),
            (("Boolean",), f"fmi{self.fmi}GetBoolean", ctypes.c_int if fmi2 else ctypes.c_bool),
            (
                ("Integer", "Enumeration") if fmi2 else ("Int64", "Enumeration"),
                "fmi2GetInteger" if fmi2 else "fmi3GetInt64",
                ctypes.c_int if fmi2 else ctypes.c_int64,
            ),
        ]
        self._output_groups = []
        for types, function, ctype in kinds:
            chosen = [v for v in self._vars.values() if v.causality == "output" and v.type in types]
            self._output_groups.append(
                (
                    dll[function],
                    [v.name for v in chosen],
                    (ctypes.c_uint * len(chosen))(*(v.valueReference for v in chosen)),
                    (ctype * len(chosen))(),
                )
            )

    def snapshot(self) -> Snapshot:
        """Save the FMU state (and the wrapper's) so that :meth:`restore` can roll back to this moment."""
        self._require_state("snapshot")
        if self._dirty:
            self._push_inputs()
        state = ctypes.c_void_p()
        self._get_state(state)
        snap = Snapshot(
            state,
            self.time,
            self.fatigue,
            self._load_val[0],
            bool(self._rest_val[0]) if self._rest_val is not None else False,
            id(self),
        )
        self._snapshots.append(snap)
        return snap

    def restore(self, snapshot: Snapshot) -> None:
        """Return to ``snapshot`` exactly: the trajectory continues as if nothing happened since."""
        if snapshot.owner != id(self) or snapshot not in self._snapshots:
            raise FatigueFMUError(self.path, "snapshot belongs to another unit or was released", time=self.time)
        self._set_state(snapshot.state)
        self.time, self.fatigue = snapshot.time, snapshot.fatigue
        self._load_val[0] = snapshot.load
        if self._rest_val is not None:
            self._rest_val[0] = snapshot.rest
        self._dirty = True

    def release(self, snapshot: Snapshot) -> None:
        """Free a snapshot's FMU state early (all are freed on close)."""
        if snapshot in self._snapshots:
            self._snapshots.remove(snapshot)
            self._free_state(self._fmu, snapshot.state)

    def predict(self, segments: Sequence[tuple[float, float]]) -> float:
        """Fatigue after applying the (load, duration) segments from now; see :meth:`predict_each`."""
        return self.predict_each(segments)[-1] if segments else self.fatigue

    def predict_each(self, segments: Sequence[tuple[float, float]]) -> list[float]:
        """Fatigue after each of the (load, duration) segments from now; the unit is left exactly as it was.

        With FMU state support this steps the FMU ahead (one variable-size step per segment) and restores it.
        Without it, the prediction extrapolates: ``f + sum(d * a * TL)`` over working segments and
        ``f + sum(d * b)`` over rest, clipped to [0, 1], where ``a`` is the fatigue gained per unit load
        and second and ``b`` the change per second at rest, both ratios of sums over the steps seen so far
        (zero before any); this is logged once per unit.
        """
        if not self.can_save_state:
            return self._extrapolate(segments)
        return self.predict_tasks([[(0.0, tl, duration) for tl, duration in segments]])[0]

    def predict_tasks(self, plans: Sequence[Sequence[tuple[float, float, float]]]) -> list[list[float]]:
        """For each plan of (walk seconds, load, work seconds) tasks, the fatigue after each task: the values
        :meth:`predict_each` gives after each task's work when the plan is the segments (0, walk),
        (load, work), ... . The plans of a batch start from one saved state, restored after each, so a batch
        costs fewer FMU calls than a call per plan; the unit is left exactly as it was.
        """
        if not self.can_save_state:
            return [
                self._extrapolate([seg for walk, tl, work in plan for seg in ((0.0, walk), (tl, work))])[1::2]
                for plan in plans
            ]
        if self._dirty:
            self._push_inputs()
        state = self._predict_state
        if state is None:
            state = self._bind_look_ahead()
        load_val, rest_val = self._load_val, self._rest_val
        saved_load = load_val[0]
        saved_rest = rest_val[0] if rest_val is not None else None
        set_state = self._set_state_c
        status = self._get_state_c(self._c, self._predict_ref)  # into the same buffer: no allocation per call
        if status > _OK_OR_WARNING:
            self._status_error("GetFMUState", status, None, None)
        out: list[list[float]] = []
        try:
            # Per plan from the saved state: per task, walking under no load, then working under its load, one
            # FMU step each. Written out with the C calls' arguments bound once per batch (the hot path).
            set_float, set_load_args = self._set_float, self._set_load_args
            set_bool, unrest_args = self._set_bool, self._unrest_args if saved_rest else None
            do_step, c, t_arg, h_arg, tail = self._do_step_c, self._c, self._t_arg, self._h_arg, self._step_tail
            get_float, get_fatigue_args, fatigue_val = self._get_float, self._get_fatigue_args, self._fatigue_val
            fmi3 = self.fmi == 3
            for k, plan in enumerate(plans):
                if k:
                    status = set_state(c, state)
                    if status > _OK_OR_WARNING:
                        self._status_error("SetFMUState", status, None, None)
                if unrest_args is not None and rest_val is not None:  # resting now; the plan's walking is no rest
                    rest_val[0] = False
                    set_bool(*unrest_args)
                t, f = self.time, self.fatigue
                after = []
                for walk, tl, work in plan:
                    if not (walk >= 0.0 and work >= 0.0 and 0.0 <= tl <= 1.0):
                        raise FatigueFMUError(
                            self.path,
                            "predict: segment needs a load in [0, 1] and a duration >= 0",
                            variable=self.variable_map.load,
                            time=t,
                            value=(walk, tl, work),
                        )
                    for load, duration in ((0.0, walk), (tl, work)):
                        if duration > 0.0:
                            load_val[0] = load
                            status = set_float(*set_load_args)
                            if status > _OK_OR_WARNING:
                                self._status_error("SetReal (predict)", status, self.variable_map.load, load, t)
                            t_arg.value = t
                            h_arg.value = duration
                            status = do_step(c, t_arg, h_arg, *tail)
                            if status > _OK_OR_WARNING or (fmi3 and (self._terminate.value or self._early.value)):
                                self._step_failed(status, t, duration)
                            t = t + duration
                    if walk > 0.0 or work > 0.0:
                        status = get_float(*get_fatigue_args)
                        f = fatigue_val[0]
                        if status > _OK_OR_WARNING or not (0.0 <= f <= 1.0):
                            raise FatigueFMUError(
                                self.path,
                                "predict: fatigue output is NaN or outside [0, 1]",
                                variable=self.variable_map.fatigue,
                                time=self.time,
                                value=f,
                                fmu_log=self._fmu_log,
                            )
                    after.append(f)
                out.append(after)
        finally:
            self._set_state(state)
            load_val[0] = saved_load
            if saved_rest is not None and rest_val is not None:
                rest_val[0] = saved_rest
            # FMU states need not hold input values: send the current ones again before the next step.
            self._dirty = True
        return out

    def _bind_look_ahead(self) -> ctypes.c_void_p:
        """The look-ahead's state buffer (returned) and the argument tuples of its C calls, built once (it runs
        several times a cycle)."""
        state = self._predict_state = ctypes.c_void_p()
        self._predict_ref = ctypes.byref(self._predict_state)
        n1 = self._n1
        self._set_load_args = (self._c, self._load_vr, self._one, self._load_val, *n1)
        self._unrest_args = None if self._rest_val is None else (self._c, self._rest_vr, self._one, self._rest_val, *n1)
        self._get_fatigue_args = (self._c, self._fatigue_vr, self._one, self._fatigue_val, *n1)
        self._step_tail = (self._no_set_prior, *self._step_args)
        return state

    def _observe(self, before: float, after: float, h: float) -> None:
        if math.isnan(before):
            return
        if self._load_val[0] > 0.0:
            self._sum_work_df += after - before
            self._sum_work_load_s += self._load_val[0] * h
        else:
            self._sum_rest_df += after - before
            self._sum_rest_s += h

    def _extrapolate(self, segments: Sequence[tuple[float, float]]) -> list[float]:
        if not self._extrapolation_logged:
            log.warning(
                "%s cannot save its state (canGetAndSetFMUstate false): fatigue predictions extrapolate "
                "the observed fatigue rates instead of stepping the FMU ahead",
                self.path,
            )
            self._extrapolation_logged = True
        a = self._sum_work_df / self._sum_work_load_s if self._sum_work_load_s > 0 else 0.0
        b = self._sum_rest_df / self._sum_rest_s if self._sum_rest_s > 0 else 0.0
        f, out = self.fatigue, []
        for tl, duration in segments:
            f += duration * (a * tl if tl > 0.0 else b)
            out.append(min(1.0, max(0.0, f)))
        return out

    def _require_state(self, what: str) -> None:
        if not self.can_save_state:
            raise FatigueFMUError(
                self.path, f"{what}: the FMU cannot save its state (canGetAndSetFMUstate is false)", time=self.time
            )

    def _get_state(self, state: ctypes.c_void_p) -> None:
        status = self._get_state_c(self._c, ctypes.byref(state))
        if status > _OK_OR_WARNING:
            self._status_error("GetFMUState", status, None, None)

    def _set_state(self, state: ctypes.c_void_p) -> None:
        status = self._set_state_c(self._c, state)
        if status > _OK_OR_WARNING:
            self._status_error("SetFMUState", status, None, None)

    def _free_state(self, fmu: Any, state: ctypes.c_void_p) -> None:
        name = "fmi2FreeFMUstate" if self.fmi == 2 else "fmi3FreeFMUState"
        fmu.dll[name](ctypes.c_void_p(fmu.component), ctypes.byref(state))

    # --- set-up helpers -------------------------------------------------------------------------------

    def _set_parameters(self, parameters: Mapping[str, Any]) -> list[Setting]:
        try:
            settings = checked_parameters(self._checked.model_description, parameters)
        except ParameterError as exc:
            raise FatigueFMUError(
                self.path, str(exc), variable=exc.variable, time=self.time, value=exc.value, code="parameter"
            ) from None
        for s in settings:
            if s.kind == "float":
                setter = "setReal" if self.fmi == 2 else f"set{s.type}"
            elif s.kind == "bool":
                setter = "setBoolean"
            else:
                setter = "setInteger" if self.fmi == 2 else f"set{'Int64' if s.type == 'Enumeration' else s.type}"
            self._guard(
                f"set {s.name}",
                # Bound now: the call runs inside _guard, within this iteration.
                lambda setter=setter, s=s: getattr(self._fmu, setter)([s.value_reference], [s.value]),
                variable=s.name,
                value=s.value,
            )
        return settings

    def _check_setup(self, settings: Sequence[Setting], status: Any) -> tuple[Finding, ...]:
        """Whether the FMU took the parameters it was given, from two sources, since neither is enough alone: its
        own warnings while it was set up (a model may keep a value and not use it, as a 3CC-r region preset keeps
        F) and each parameter read back after initialisation (a model may replace a value without a word).
        Raises for a parameter the FMU says it ignores or reads back changed; returns the other warnings as
        advisory findings."""
        said, self._setup_warnings = self._setup_warnings or [], None
        for text in filter(_IGNORED.search, said):
            # The parameter the warning is about: of those set, the one it names first (the sentence's subject,
            # as in "F set but ignored: region = grip uses its preset").
            named = [(m.start(), s) for s in settings if (m := _mention(s.name).search(text))]
            if named:
                s = min(named, key=lambda pair: pair[0])[1]
                raise FatigueFMUError(
                    self.path,
                    f"parameter {s.name!r} was set but the FMU ignores it; its log at initialisation: {text!r}",
                    variable=s.name,
                    value=s.value,
                    code="parameter-ignored",
                )
        for s in settings:
            back = self._read_back(s)
            same = (
                math.isclose(back, s.value, rel_tol=1e-6 if s.type == "Float32" else 0.0)
                if s.kind == "float"
                else back == s.value
            )
            if not same:
                raise FatigueFMUError(
                    self.path,
                    f"parameter {s.name!r} was set to {s.value!r} but reads back as {back!r} after initialisation: "
                    "the FMU replaced it",
                    variable=s.name,
                    value=s.value,
                    code="parameter-ignored",
                )
        found = [finding("initialisation-warning", f"the FMU warned while it was set up: {text}") for text in said]
        if status == 1 and not said:  # fmi2Warning / fmi3Warning from ExitInitializationMode, with no message
            found.append(finding("initialisation-warning", "ExitInitializationMode returned Warning (no message)"))
        return tuple(found)

    def _read_back(self, s: Setting) -> Any:
        """The value of the parameter of ``s`` as the FMU reports it now (of the kind it was set as)."""
        if s.kind == "float":
            getter = "getReal" if self.fmi == 2 else f"get{s.type}"
        elif s.kind == "bool":
            getter = "getBoolean"
        else:
            getter = "getInteger" if self.fmi == 2 else f"get{'Int64' if s.type == 'Enumeration' else s.type}"
        (value,) = self._guard(
            f"read back {s.name}", lambda: getattr(self._fmu, getter)([s.value_reference]), variable=s.name
        )
        return float(value) if s.kind == "float" else bool(value) if s.kind == "bool" else int(value)

    def _start(self, name: str, default: float) -> float:
        start = self._vars[name].start
        try:
            return float(start) if start is not None else default
        except ValueError:
            return default

    def _guard(self, what: str, call: Any, variable: str | None = None, value: Any = None) -> Any:
        try:
            return call()
        except FatigueFMUError:
            raise
        except Exception as exc:  # fmpy raises FMICallException or plain Exception
            raise FatigueFMUError(
                self.path,
                f"{what} failed: {exc}",
                variable=variable,
                time=self.time,
                value=value,
                fmu_log=self._fmu_log,
            ) from None

    def _log_fmi2(self, env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        self._record(status, category, message)

    def _log_fmi3(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self._record(status, category, message)

    def _record(self, status: int, category: bytes, message: bytes) -> None:
        text = (message or b"").decode("utf-8", "replace")
        kind = (category or b"").decode("utf-8", "replace")
        self._fmu_log.append(text)
        if self._setup_warnings is not None and (status > 0 or "warn" in kind.lower()):
            self._setup_warnings.append(text)
        log.log(
            logging.WARNING if status > 0 else logging.DEBUG,
            "%s [%s]: %s",
            self.path.name,
            kind,
            text,
        )
