"""Pacing a watched run: hold the simulation back so that a person at the window can follow it.

A :class:`Pacer` is told the simulated time reached (:meth:`Pacer.pace`) and sleeps until the wall clock
catches up with it, ``speed`` times faster than real time. It paces against its start, not against the
last call, so sleeps that overshoot or cycles that run late do not add up to drift; behind schedule it never
sleeps (it catches up by running flat out). The granularity is the caller's: once per cycle, or once for a
whole span of still cycles crossed at once (the next-event engine), the pace holds either way.

No simulator here: the clock and the sleep are injectable, so tests run it on a fake clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


def check_speed(speed: float) -> float:
    """``speed`` as a float if it is a valid watching speed (> 0, or inf for as fast as possible), else
    ValueError naming the value."""
    try:
        value = float(speed)
    except (TypeError, ValueError):
        raise ValueError(f"gui speed must be a number > 0 (or inf), got {speed!r}") from None
    if not value > 0:  # (also refuses NaN)
        raise ValueError(f"gui speed must be > 0 (or inf for as fast as possible), got {speed!r}")
    return value


class Pacer:
    """Sleeps until ``simulated seconds / speed`` of wall time have passed since the start.

    ``speed`` 1 is real time, 10 plays ten times faster; 0 or inf does not pace at all. The start is the
    first :meth:`pace` call (or :meth:`start`): the set-up before the first cycle is not made up for.
    """

    def __init__(
        self,
        speed: float = 1.0,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if speed != 0:
            check_speed(speed)
        self.speed = float(speed)
        self._clock, self._sleep = clock, sleep
        self._origin: tuple[float, float] | None = None  # (wall clock, simulated time) at the start

    @property
    def paced(self) -> bool:
        """False for speed 0 or inf: :meth:`pace` returns at once."""
        return 0 < self.speed < math.inf

    def start(self, simulated_t: float = 0.0) -> None:
        """Anchor the pace: wall time now corresponds to ``simulated_t``."""
        self._origin = (self._clock(), simulated_t)

    def pace(self, simulated_t: float) -> float:
        """Wait until the wall clock has caught up with ``simulated_t``; returns the seconds slept (0 when
        behind, unpaced or anchoring)."""
        if not self.paced:
            return 0.0
        if self._origin is None:
            self.start(simulated_t)
            return 0.0
        wall0, sim0 = self._origin
        due = wall0 + (simulated_t - sim0) / self.speed
        wait = due - self._clock()
        if wait <= 0:
            return 0.0
        self._sleep(wait)
        return wait
