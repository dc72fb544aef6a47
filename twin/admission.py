"""The shield's admission: the plan a human's tasks would follow after its running task, as the master will
execute it, and its peak.

The shield (:mod:`.shield`) checks a plan's peak by look-ahead or by the certified bound; the admission makes
the plan from the floor, on the master's step grid. The master changes a human's loads only at the start of a
cycle, from the cell's observation at that instant (:meth:`Floor.load_changes`): a task's load is on during
the step that starts at grid time ``g`` exactly when the human is working at ``g`` (its walk over, its work not
done), and a task queued after another starts at the first grid time at which the other is done. So a task
whose walk ends at ``x_w`` and whose work ends at ``x_e`` (seconds from now) loads the steps ``k`` with
``x_w <= k h < x_e``; the plan rests before them and the next task starts at the first of the others. A
grid time within a millionth of a step of ``x_w`` or ``x_e`` counts as loaded (the cell's own rounding may go
either way there).

Where the future is not known the plan is pessimistic: each task not yet started takes the work time of a
human at the shield's limit (the floor slows a human by its scalar fatigue, the most tired region's, loaded
by the task or not, and a shielded human starts a task at or below the limit), and a joint task whose robot
is still on its way has its human walk in at once. The running task is taken as the cell has it: the walking
and the work it has left. The auction prices every human bid's peak with it and the rules look ahead at their
picks with it; a bundle is given only if it is admitted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fatigue_auction.allocators.round_builder import PlannedTask
    from fatigue_auction.twin.floor import Floor
    from fatigue_auction.twin.human import HumanFatigue
    from fatigue_auction.twin.shield import Shield

GRID_TOL = 1e-6  # in steps: a boundary this close to a grid time may fall on either side of it


def loaded_steps(start: int, walk_end: float, work_end: float, h: float) -> tuple[int, int]:
    """The first and one past the last step (counted from now) whose load the master sets for a task
    dispatched at step ``start`` whose walk ends ``walk_end`` and whose work ends ``work_end`` seconds from now:
    the steps ``k`` with ``walk_end <= k h < work_end``, a boundary within ``GRID_TOL`` of a step counted on the
    loaded side. No work: an empty range at the end of the walk."""
    first = max(start, math.ceil(walk_end / h - GRID_TOL))
    if not work_end > walk_end:
        return first, first
    return first, max(first, math.ceil(work_end / h + GRID_TOL))


class Admission:
    """The shield's admission of one episode's humans: the plan a human's tasks would follow after its running
    task, on the master's step grid, pessimistic where it is not known, and the peak of that plan."""

    def __init__(self, shield: Shield, floor: Floor, humans: Mapping[int, HumanFatigue]) -> None:
        self.shield, self._floor, self._humans = shield, floor, humans

    def admits(self, peak: float) -> bool:
        """Whether a bundle of this peak may be given (NaN, a robot's bid: yes)."""
        return not peak > self.shield.limit

    def peaks(self, index: int, now: float, plans: Sequence[Sequence[PlannedTask]]) -> list[float]:
        """The peak fatigue of human ``index`` over each plan of (walk s, loads, drawn work s) tasks that would
        follow its running task, at time ``now`` (a step of the master: the human's FMUs are at ``now``)."""
        return self.shield.peaks(self._humans[index], self.plans(index, now, plans))

    def plans(self, index: int, now: float, plans: Sequence[Sequence[PlannedTask]]) -> list[list[PlannedTask]]:
        """Each plan as the master will execute it, after human ``index``'s running task: (rest s, loads, loaded
        s) tasks whose boundaries are whole steps from ``now`` (see the module note)."""
        floor, h = self._floor, self.shield.h
        a = floor.agents[index]
        prefix: list[PlannedTask] = []
        start = 0  # the step at which the plan's first task starts
        if a.current is not None:
            prefix, start = self._running(index, h)
        out = []
        for plan in plans:
            steps, k = list(prefix), start
            for walk, loads, drawn in plan:
                walk_end = k * h + walk
                first, end = loaded_steps(k, walk_end, walk_end + floor.work_s(a, drawn, self.shield.limit), h)
                steps.append(((first - k) * h, loads, (end - first) * h))
                k = end
            out.append(steps)
        return out

    def _running(self, index: int, h: float) -> tuple[list[PlannedTask], int]:
        """The running task of human ``index`` on the grid, and the step at which its next task may start."""
        floor, limit = self._floor, self.shield.limit
        a = floor.agents[index]
        assert a.current is not None
        loads = floor.task_loads(a.current)
        run = floor.joint.get(a.current)
        if run is not None and run.phase != "work":
            # The robot is on its way ("travel": its arrival is not known, so the human walks in now) or there
            # ("ready": this cycle's dispatch sends the human, its work time set by its fatigue now).
            task = floor.workflow.tasks[a.current]
            fatigue = self._humans[index].fatigue if run.phase == "ready" else max(limit, self._humans[index].fatigue)
            walk = floor.cell.plan_human_path(run.station, human=a.slot)
            work = floor.work_s(a, task.human_s, fatigue) * floor.workflow.config.joint_time_factor
        else:
            walk, work = floor.cell.human_time_left(a.slot)
        first, end = loaded_steps(0, walk, walk + work, h)
        return [(first * h, loads, (end - first) * h)], end
