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

Where the future is not known the plan is pessimistic. A task not yet started takes between the work time of
a human at the fatigue floor (``fatigue_floor``: the offset the project's FMUs never fall below) and that of a
human at the shield's limit (the floor slows a human by its scalar fatigue, the most tired region's, loaded by
the task or not, and a shielded human starts a task at or below the limit). So a task's load covers every
step it may load: from its walk's end after the earliest end of the tasks before it to its work's end at the
latest, each region under the largest load any task may put on it then. Waits the plan cannot know are left
out (a task held by the station interlock, a joint task whose robot is still on its way: planned to start at
once). The running task is taken as the cell has it: the walking and the work it has left. The auction prices
every human bid's peak with it and the rules look ahead at their picks with it; a bundle is given only if it
is admitted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import pairwise
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fatigue_auction.allocators.round_builder import PlannedTask
    from fatigue_auction.twin.estimator import ParticleFilter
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
    task, on the master's step grid, pessimistic where it is not known, and the peak of that plan.
    ``fatigue_floor`` is the least fatigue a human can have (a lower bound of its work time). With
    ``estimators`` (the estimated shield: a particle filter per human) a plan's peak is the filter's quantile
    ``shield.config.quantile`` of it over its particles instead of the model's look-ahead."""

    def __init__(
        self,
        shield: Shield,
        floor: Floor,
        humans: Mapping[int, HumanFatigue],
        fatigue_floor: float = 0.0,
        estimators: Mapping[int, ParticleFilter] | None = None,
    ) -> None:
        self.shield, self._floor, self._humans, self.fatigue_floor = shield, floor, humans, fatigue_floor
        self.estimators = estimators

    def admits(self, peak: float) -> bool:
        """Whether a bundle of this peak may be given (NaN, a robot's bid: yes)."""
        return not peak > self.shield.limit

    def peaks(self, index: int, now: float, plans: Sequence[Sequence[PlannedTask]]) -> list[float]:
        """The peak fatigue of human ``index`` over each plan of (walk s, loads, drawn work s) tasks that would
        follow its running task, at time ``now`` (a step of the master: the human's FMUs are at ``now``)."""
        planned = self.plans(index, now, plans)
        if self.estimators is not None:
            human = self._humans[index]
            projected = [[(rest, human.project(loads), work) for rest, loads, work in plan] for plan in planned]
            return self.estimators[index].peaks(projected, self.shield.config.quantile)
        return self.shield.peaks(self._humans[index], planned)

    def plans(self, index: int, now: float, plans: Sequence[Sequence[PlannedTask]]) -> list[list[PlannedTask]]:
        """Each plan as the master will execute it, after human ``index``'s running task: (rest s, loads, loaded
        s) segments whose boundaries are whole steps from ``now`` (see the module note)."""
        floor, h, limit = self._floor, self.shield.h, self.shield.limit
        a = floor.agents[index]
        windows: list[tuple[int, int, Mapping[str, float]]] = []  # (first, end) steps loaded, and the loads
        start = 0  # the step at which the plan's first task starts (the same at the earliest and the latest)
        if a.current is not None:
            first, start, loads = self._running(index, h)
            windows.append((first, start, loads))
        out = []
        for plan in plans:
            tasks, early, late = list(windows), start, start
            for walk, loads, drawn in plan:
                # The earliest this task's load may start, and the latest it may end.
                first, _ = loaded_steps(early, early * h + walk, early * h + walk, h)
                _, end = loaded_steps(late, late * h + walk, late * h + walk + floor.work_s(a, drawn, limit), h)
                _, early = loaded_steps(
                    early, early * h + walk, early * h + walk + floor.work_s(a, drawn, self.fatigue_floor), h
                )
                late = end
                tasks.append((first, end, loads))
            out.append(timeline(tasks, h))
        return out

    def _running(self, index: int, h: float) -> tuple[int, int, Mapping[str, float]]:
        """The running task of human ``index`` on the grid: its first and one past its last loaded step, and
        its loads. Its end is where the next task may start."""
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
        return first, end, loads


def timeline(windows: Sequence[tuple[int, int, Mapping[str, float]]], h: float) -> list[PlannedTask]:
    """Loaded windows of steps ((first, end) steps from now, loads), which may overlap, as (rest s, loads, loaded
    s) segments in order: each step under, per region, the largest load of the windows that hold it."""
    cuts = sorted({0, *(k for first, end, _ in windows for k in (first, end))})
    out: list[PlannedTask] = []
    rest = 0
    for k0, k1 in pairwise(cuts):
        held = [loads for first, end, loads in windows if first <= k0 and k1 <= end]
        if not held:
            rest += k1 - k0
            continue
        loads = held[0] if len(held) == 1 else {r: max(x.get(r, 0.0) for x in held) for r in set().union(*held)}
        if out and rest == 0 and out[-1][1] == loads:  # (a window of the same loads goes on)
            out[-1] = (out[-1][0], loads, out[-1][2] + (k1 - k0) * h)
        else:
            out.append((rest * h, loads, (k1 - k0) * h))
        rest = 0
    return out
