"""Step every human's fatigue units over a span of communication steps at once (the event engine's FMU part).

Across a still span the loads do not change, but the fatigue per step is still logged and a semaphore colour
change ends the span, so the units are still stepped at h, one doStep and one read per step and unit. The
compiled loop (``stepper/stepper.c``, built with the machine's C compiler like the FMUs and kept in the same
cache) makes those calls through the FMI function pointers of each unit's own binary, so a third-party
Co-Simulation FMU goes through it too. Each step does what :meth:`FatigueUnit.step` does, in the same order,
and a failed call, a NaN or a value outside [0, 1] raises the unit's own error for that step.

Units the loop cannot drive (Model Exchange units integrated in Python, units isolated in a child process,
an FMU without state saving whose look-ahead learns from every step) are stepped in Python, with the same
stopping rule.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from fatigue_auction.fmus.build import CFLAGS, FMUBuildError, _compiler, _compiler_id, cache_dir
from fatigue_auction.fmus.interface import FatigueModel
from fatigue_auction.fmus.unit import FatigueUnit

SOURCE = Path(__file__).resolve().parent / "stepper" / "stepper.c"
CHUNK = 4096  # steps per compiled call (the output buffer's rows)
_FAIL_STEP_STATUS, _FAIL_STEP_EARLY, _FAIL_GET_STATUS, _FAIL_RANGE = 1, 2, 3, 4


@functools.lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The compiled stepper (the span loop and the shield's look-ahead), built into the FMU cache on first use
    (keyed by source, flags and compiler)."""
    setup = "\0".join((" ".join(CFLAGS), _compiler_id())).encode()
    key = hashlib.sha256(setup + b"\0" + SOURCE.read_bytes()).hexdigest()[:16]
    target = cache_dir() / f"stepper-{key}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=".stepper.", suffix=".so", dir=target.parent)
        os.close(fd)
        try:
            cmd = [_compiler(), *CFLAGS, str(SOURCE), "-o", partial]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)  # its error is reported below
            if proc.returncode != 0:
                raise FMUBuildError(f"{SOURCE}: compiling the span stepper failed:\n{proc.stderr.strip()}")
            os.replace(partial, target)  # atomic: concurrent workers never load a half-written library
        finally:
            Path(partial).unlink(missing_ok=True)
    lib = ctypes.CDLL(str(target))
    p = ctypes.POINTER
    lib.step_span.restype = ctypes.c_int
    lib.step_span.argtypes = [
        ctypes.c_int,
        p(ctypes.c_void_p),
        p(ctypes.c_int),
        p(ctypes.c_void_p),
        p(ctypes.c_void_p),
        p(ctypes.c_uint),
        p(ctypes.c_double),
        ctypes.c_double,
        ctypes.c_int,
        p(ctypes.c_int),
        ctypes.c_int,
        ctypes.c_double,
        ctypes.c_double,
        p(ctypes.c_int),
        p(ctypes.c_double),
        p(ctypes.c_double),
        p(ctypes.c_int),
    ]
    lib.peak_plans.restype = ctypes.c_int  # the shield's look-ahead (fmus/peaks.py)
    v = ctypes.c_void_p
    lib.peak_plans.argtypes = [
        v,
        ctypes.c_int,
        v,
        v,
        v,
        v,
        v,
        v,
        ctypes.c_uint,
        ctypes.c_uint,
        ctypes.c_uint,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_int,
        p(ctypes.c_int),
        p(ctypes.c_double),
        p(ctypes.c_double),
        ctypes.c_int,
        p(ctypes.c_double),
        p(ctypes.c_int),
        p(ctypes.c_int),
    ]
    return lib


def address(function: Any) -> int:
    """A ctypes function's address, for the compiled loop to call it."""
    value = ctypes.cast(function, ctypes.c_void_p).value
    if value is None:
        raise ValueError(f"{function!r}: a null function pointer")
    return value


def compiled(unit: FatigueModel) -> TypeGuard[FatigueUnit]:
    """Whether the compiled loop can step ``unit``: an in-process Co-Simulation unit whose steps the Python
    wrapper does not need to see (its look-ahead saves the FMU state rather than learning from the steps)."""
    return type(unit) is FatigueUnit and unit.can_save_state


class SpanStepper:
    """Steps the units of several humans (``units[k]``: human k's units, in the order their maximum is taken)
    over spans; ``green_max`` and ``red_min`` are the semaphore's thresholds."""

    def __init__(self, units: Sequence[Sequence[FatigueModel]], green_max: float, red_min: float) -> None:
        self.units = [u for group in units for u in group]
        self.human_of = [k for k, group in enumerate(units) for _ in group]
        self.n_humans = len(units)
        self.green_max, self.red_min = green_max, red_min
        fast = [u for u in self.units if compiled(u)]
        self.compiled = bool(self.units) and len(fast) == len(self.units)
        self._fast = fast  # the units as the compiled loop steps them (all of them, when it does)
        if self.compiled:
            self._bind()

    def _bind(self) -> None:
        n, units = len(self.units), self._fast
        self._lib = library()
        self._components = (ctypes.c_void_p * n)(*(u._c.value for u in units))
        self._fmi = (ctypes.c_int * n)(*(u.fmi for u in units))
        self._do_step = (ctypes.c_void_p * n)(*(address(u._do_step_c) for u in units))
        self._get = (ctypes.c_void_p * n)(*(address(u._get_float) for u in units))
        self._vr = (ctypes.c_uint * n)(*(u._fatigue_vr[0] for u in units))
        self._human_of = (ctypes.c_int * n)(*self.human_of)
        self._times = (ctypes.c_double * n)()
        self._colours = (ctypes.c_int * self.n_humans)()
        self._scratch = (ctypes.c_double * self.n_humans)()
        self._failure = (ctypes.c_int * 4)()
        self._out = np.empty((CHUNK, n))
        self._out_arg = self._out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def colour(self, f: float) -> int:
        """The semaphore's colour code of ``f`` (as ``SemaphoreConfig.colour``)."""
        return 0 if f <= self.green_max else (2 if f >= self.red_min else 1)

    def step(self, h: float, max_steps: int, colours: Sequence[int]) -> np.ndarray:
        """Step every unit by ``h`` up to ``max_steps`` times with its current load, stopping after the first
        step at which a human's colour (the largest of its units) differs from ``colours``; returns the units'
        fatigue after each step done (steps x units). The units are left as after those steps."""
        if not self.compiled:  # each unit's own step sends its inputs (an isolated unit has no _push_inputs)
            return self._step_python(h, max_steps, colours)
        for u in self._fast:
            if u._dirty:  # the load set before the span, sent once (FatigueUnit.step would send it first)
                u._push_inputs()
        blocks, done = [], 0
        self._colours[:] = list(colours)
        while done < max_steps:
            want = min(CHUNK, max_steps - done)
            self._times[:] = [u.time for u in self.units]
            steps = self._lib.step_span(
                len(self.units),
                self._components,
                self._fmi,
                self._do_step,
                self._get,
                self._vr,
                self._times,
                h,
                want,
                self._human_of,
                self.n_humans,
                self.green_max,
                self.red_min,
                self._colours,
                self._out_arg,
                self._scratch,
                self._failure,
            )
            if self._failure[2]:
                self._sync_failed(steps)
                self._raise(h)
            if steps:
                for unit, t, f in zip(self.units, self._times, self._out[steps - 1].tolist(), strict=True):
                    unit.time, unit.fatigue = t, f
            blocks.append(self._out[:steps].copy())
            done += steps
            if steps < want:  # a colour changed
                break
        return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)

    def _sync_failed(self, steps: int) -> None:
        """The Python units' time and fatigue after a failing compiled call: its failing step's units before
        the failing one did that step too."""
        failed_step, failed_unit = self._failure[0], self._failure[1]
        for i, u in enumerate(self.units):
            u.time = self._times[i]
            last = failed_step if i < failed_unit else steps - 1
            if last >= 0:
                u.fatigue = float(self._out[last, i])

    def _raise(self, h: float) -> None:
        step, i, kind, status = self._failure
        unit = self._fast[i]
        if kind in (_FAIL_STEP_STATUS, _FAIL_STEP_EARLY):
            unit._step_failed(status, unit.time, h)  # the time the failing step started from
        unit._checked_fatigue(status, float(self._out[step, i]) if kind == _FAIL_RANGE else unit._fatigue_val[0])
        raise AssertionError("the span stepper reported a failure the unit does not raise")  # pragma: no cover

    def _step_python(self, h: float, max_steps: int, colours: Sequence[int]) -> np.ndarray:
        units, human_of, n_humans = self.units, self.human_of, self.n_humans
        rows = []
        for _ in range(max_steps):
            row = [u.step(h) for u in units]
            rows.append(row)
            peak = [-1.0] * n_humans
            for k, f in zip(human_of, row, strict=True):
                if f > peak[k]:
                    peak[k] = f
            if any(self.colour(f) != c for f, c in zip(peak, colours, strict=True)):
                break
        return np.asarray(rows, dtype=float).reshape(len(rows), len(units))
