"""The largest fatigue a unit reaches over planned load segments, stepped at the communication step: the
fatigue shield's look-ahead (``twin/shield.py``).

The pricing's look-ahead (:meth:`FatigueUnit.predict_tasks`) steps each segment in one FMU step and reads the
fatigue at its end; the shield must know the peak at every instant, which for a model of unknown shape means
reading the output after every step of h, and over the rest after the plan for as long as the output still
rises (how long a muscle keeps fatiguing after work depends on the model and its parameters). For an
in-process Co-Simulation unit with state saving the steps run in the compiled loop of ``stepper/stepper.c``
(through the unit's own FMI function pointers, so any FMU), from the unit's saved state, which is restored
afterwards. Any other unit steps the same segments through its own :meth:`predict_each` (one output per step
of h).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence

import numpy as np

from fatigue_auction.fmus.interface import FatigueFMUError, FatigueModel
from fatigue_auction.fmus.span import address, compiled, library
from fatigue_auction.fmus.unit import FatigueUnit

Segment = tuple[float, float]  # (load, seconds); a load of 0 is rest
_FAIL_STEP_STATUS, _FAIL_STEP_EARLY, _FAIL_GET_STATUS, _FAIL_RANGE, _FAIL_SET_STATE, _FAIL_SET_INPUT = 1, 2, 3, 4, 5, 6


def plan_peaks(
    unit: FatigueModel, plans: Sequence[Sequence[Segment]], h: float, tail_max_s: float = 0.0
) -> list[float]:
    """Per plan of (load, seconds) segments, the largest fatigue ``unit`` would have from now (its current value
    included) over the plan, read after every step of ``h`` (a segment's last step takes what is left of it),
    and over the rest that follows it for as long as the fatigue still rises, at most ``tail_max_s``: the
    after-work rise of the FMU at hand, however long it lasts (a muscle relaxing after work still fatigues for a
    while; how long depends on the model and its parameters). A fatigue still rising after ``tail_max_s`` of rest
    is an error: no peak over the plan can be given. The unit is left exactly as it was."""
    if not h > 0:
        raise ValueError(f"the look-ahead step must be > 0, got {h!r}")
    if not 0.0 <= tail_max_s < math.inf:
        raise ValueError(f"the look-ahead's rest after a plan must be finite and >= 0, got {tail_max_s!r}")
    for plan in plans:
        for load, seconds in plan:
            if not (0.0 <= load <= 1.0 and 0.0 <= seconds < math.inf):
                raise FatigueFMUError(
                    getattr(unit, "path", "fatigue unit"),
                    "shield look-ahead: a segment needs a load in [0, 1] and a finite duration >= 0",
                    variable=None,
                    time=unit.time,
                    value=(load, seconds),
                )
    tail_steps = math.ceil(tail_max_s / h - 1e-9)
    now = unit.fatigue
    if compiled(unit):
        peaks, still_rising = _compiled(unit, plans, h, tail_steps)
    else:
        peaks, still_rising = [], []
        for plan in plans:
            peak, rising = _stepped(unit, split(plan, h), h, tail_steps)
            peaks.append(peak)
            still_rising.append(rising)
    if any(still_rising):
        raise FatigueFMUError(
            getattr(unit, "path", "fatigue unit"),
            f"shield look-ahead: the fatigue still rises after {tail_max_s:g} s of rest after the plan, so the "
            "shield cannot bound its peak (a longer shield.tail_max_s, or an FMU that recovers at rest)",
            variable=getattr(getattr(unit, "variable_map", None), "fatigue", None),
            time=unit.time,
            value=unit.fatigue,
        )
    return [max(now, p) for p in peaks]


def _stepped(unit: FatigueModel, steps: list[Segment], h: float, tail_steps: int) -> tuple[float, bool]:
    """One plan's peak through the unit's own :meth:`predict_each` (the steps, then rest at ``h`` while the
    fatigue rises, at most ``tail_steps`` steps: looked ahead in growing chunks), and whether it still rose at
    the last of them."""
    chunk = min(tail_steps, 64)
    while True:
        values = unit.predict_each([*steps, *[(0.0, h)] * chunk]) if steps or chunk else []
        n = len(steps)
        peak = max([unit.fatigue, *values])
        before = values[n - 1] if n else unit.fatigue
        for k, value in enumerate(values[n:]):
            if not value > before:
                return max([unit.fatigue, *values[: n + k + 1]]), False
            before = value
        if chunk >= tail_steps:
            return peak, tail_steps > 0
        chunk = min(tail_steps, 4 * chunk)


def split(plan: Sequence[Segment], h: float) -> list[Segment]:
    """The plan's segments cut into steps of ``h``, as the compiled loop steps them."""
    out = []
    for load, seconds in plan:
        left = seconds
        while left > 0.0:
            dt = left if left <= h * (1.0 + 1e-6) else h
            out.append((load, dt))
            left -= dt
    return out


def _compiled(
    unit: FatigueUnit, plans: Sequence[Sequence[Segment]], h: float, tail_steps: int
) -> tuple[list[float], list[bool]]:
    if unit._dirty:  # the current inputs go into the saved state
        unit._push_inputs()
    state = unit._predict_state
    if state is None:
        state = unit._bind_look_ahead()
    status = unit._get_state_c(unit._c, unit._predict_ref)
    if status > 1:
        unit._status_error("GetFMUState", status, None, None)
    ptr = np.zeros(len(plans) + 1, dtype=np.intc)
    np.cumsum([len(plan) for plan in plans], out=ptr[1:])
    segments = np.array([seg for plan in plans for seg in plan], dtype=float).reshape(-1, 2)
    loads, seconds = np.ascontiguousarray(segments[:, 0]), np.ascontiguousarray(segments[:, 1])
    peaks = np.empty(len(plans))
    still_rising = np.zeros(len(plans), dtype=np.intc)
    failure = (ctypes.c_int * 4)()
    dbl, i = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    rest_vr = unit._rest_vr
    rest = rest_vr is not None
    try:
        library().peak_plans(
            unit._c.value,
            unit.fmi,
            address(unit._do_step_c),
            address(unit._get_float),
            address(unit._set_float),
            address(unit._set_bool) if rest else None,
            address(unit._set_state_c),
            state.value,
            unit._fatigue_vr[0],
            unit._load_vr[0],
            rest_vr[0] if rest_vr is not None else 0,
            unit.time,
            h,
            len(plans),
            ptr.ctypes.data_as(i),
            loads.ctypes.data_as(dbl),
            seconds.ctypes.data_as(dbl),
            tail_steps,
            peaks.ctypes.data_as(dbl),
            still_rising.ctypes.data_as(i),
            failure,
        )
        if failure[2]:
            _raise(unit, failure, peaks, h)
    finally:
        unit._set_state(state)
        unit._dirty = True  # FMU states need not hold input values: send the current ones before the next step
    return peaks.tolist(), [bool(r) for r in still_rising]


def _raise(unit, failure, peaks: np.ndarray, h: float) -> None:
    plan, _, kind, status = failure
    if kind in (_FAIL_STEP_STATUS, _FAIL_STEP_EARLY):
        unit._step_failed(status, unit.time, h)
    if kind == _FAIL_SET_STATE:
        unit._status_error("SetFMUState (shield look-ahead)", status, None, None)
    if kind == _FAIL_SET_INPUT:
        unit._status_error("SetReal/SetBoolean (shield look-ahead)", status, unit.variable_map.load, None)
    unit._checked_fatigue(status, float(peaks[plan]) if kind == _FAIL_RANGE else unit._fatigue_val[0])
    raise AssertionError("the look-ahead reported a failure the unit does not raise")  # pragma: no cover
