"""The shield's admission: the plan a human's tasks would follow after its running task, and its peak.

The shield (:mod:`.shield`) checks a plan's peak by look-ahead or by the certified bound; the admission makes
the plan from the floor, pessimistic where the future is not known: the running task's remainder counts as
work under its loads, and each task takes the work time of a human at the shield's limit (a human is slower
when tired, and a shielded human starts a task at or below the limit). The auction prices every human bid's
peak with it and the rules look ahead at their picks with it; a bundle is given only if it is admitted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fatigue_auction.allocators.round_builder import PlannedTask
    from fatigue_auction.twin.floor import Floor
    from fatigue_auction.twin.human import HumanFatigue
    from fatigue_auction.twin.shield import Shield


class Admission:
    """The shield's admission of one episode's humans: the plan a human's tasks would follow after its running
    task, made pessimistic where it is not known, and the peak of that plan."""

    def __init__(self, shield: Shield, floor: Floor, humans: Mapping[int, HumanFatigue]) -> None:
        self.shield, self._floor, self._humans = shield, floor, humans

    def admits(self, peak: float) -> bool:
        """Whether a bundle of this peak may be given (NaN, a robot's bid: yes)."""
        return not peak > self.shield.limit

    def peaks(self, index: int, now: float, plans: Sequence[Sequence[PlannedTask]]) -> list[float]:
        """The peak fatigue of human ``index`` over each plan of (walk s, loads, drawn work s) tasks that would
        follow its running task, at time ``now``. Pessimistic where the plan is not known: the running task's
        remainder counts as work under its loads, and each task takes the work time of a human at the
        shield's limit (a human is slower when tired and starts a task at or below it)."""
        floor, limit = self._floor, self.shield.limit
        a = floor.agents[index]
        prefix: list[PlannedTask] = []
        if a.current is not None and a.remaining(now) > 0.0:
            prefix = [(0.0, floor.task_loads(a.current), a.remaining(now))]
        return self.shield.peaks(
            self._humans[index],
            [prefix + [(walk, loads, floor.work_s(a, drawn, limit)) for walk, loads, drawn in plan] for plan in plans],
        )
