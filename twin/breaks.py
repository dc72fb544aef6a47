"""Rest breaks: when each human takes no new work and rests, as data (the scenario's [breaks] section).

Human k's breaks begin at ``first_s + k * stagger_s + i * every_s`` (i = 0, 1, ...) and last ``length_s``. A
human finishes the task in hand when a break begins, takes nothing new until it ends, and rests in between;
``every_s = 0`` means no breaks. A break's start and end are events: the auction re-allocates the work then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fatigue_auction.twin.scenario import require


@dataclass(frozen=True)
class BreaksConfig:
    every_s: float
    length_s: float
    first_s: float
    stagger_s: float

    def __post_init__(self) -> None:
        require(self.every_s >= 0, "every_s", "must be >= 0 (0: no breaks)")
        if self.every_s > 0:
            require(0 < self.length_s < self.every_s, "length_s", "must be > 0 and shorter than every_s")
        require(self.first_s >= 0, "first_s", "must be >= 0")
        require(self.stagger_s >= 0, "stagger_s", "must be >= 0")

    def on_break(self, human: int, t: float) -> bool:
        """Whether human ``human`` is on a break at time ``t``."""
        if self.every_s == 0:
            return False
        since = t - self.first_s - human * self.stagger_s
        return since >= 0 and math.fmod(since, self.every_s) < self.length_s

    def first_change_cycle(self, human: int, first: int, last: int, h: float) -> int:
        """The first cycle from ``first`` on (at most ``last``) whose start ``cycle * h`` finds human
        ``human`` on a break if it was not at cycle ``first - 1``, or back if it was: found near the next
        start or end of a break, then decided by ``on_break`` itself on each cycle's time."""
        if self.every_s == 0 or first >= last:
            return last
        before = self.on_break(human, (first - 1) * h)
        since = (first - 1) * h - self.first_s - human * self.stagger_s
        if since < 0:
            ahead = -since  # to the first break
        else:
            phase = math.fmod(since, self.every_s)
            ahead = self.length_s - phase if phase < self.length_s else self.every_s - phase
        cycle = max(first, min(last, math.floor(((first - 1) * h + ahead) / h) - 2))
        if cycle > first and self.on_break(human, (cycle - 1) * h) != before:
            cycle = first  # rounding put the estimate past the change: look from the start
        while cycle < last and self.on_break(human, cycle * h) == before:
            cycle += 1
        return cycle
