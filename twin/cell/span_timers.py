"""The agents' timers across a still span, compiled: the event engine crosses many still steps at once.

Each function repeats, step after step, the timer arithmetic of one still step (:meth:`RobotState.dwell`,
:meth:`HumanState.work_timers`, the cell clock's ``time_s += h``), operation for operation, so that a span of
``k`` steps leaves the same floats as ``k`` calls of the step-by-step cell. A test holds them to that.
"""

from __future__ import annotations

from fatigue_auction.allocators.jit import njit


@njit(cache=True)
def dwell_span(left: float, dt: float, n: int, max_steps: int) -> tuple[int, float]:
    """A dwelling robot: (steps before the one in which its dwell ends, at most ``max_steps``; the dwell
    left after them). Each step is ``n`` sub-steps of ``dt``, as in ``RobotState.dwell``."""
    for s in range(max_steps):
        x = left
        for _ in range(n):
            x -= dt
            if x <= 1e-12:
                return s, left
        left = x
    return max_steps, left


@njit(cache=True)
def work_span(worked: float, left: float, dt: float, n: int, max_steps: int) -> tuple[int, float, float]:
    """A working human: (steps before the one in which its work ends, at most ``max_steps``; worked and
    dwell left after them), as ``HumanState.work_timers`` step after step."""
    for s in range(max_steps):
        w, x = worked, left
        for _ in range(n):
            used = x if x < dt else dt  # min(dt, x), as Python picks
            w += used
            x -= used
            if x <= 1e-12:
                return s, worked, left
        worked, left = w, x
    return max_steps, worked, left


@njit(cache=True)
def clock_span(t: float, h: float, steps: int) -> float:
    """The cell clock after ``steps`` still steps: ``t += h`` each (not ``t + steps * h``: another float)."""
    for _ in range(steps):
        t += h
    return t
