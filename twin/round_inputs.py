"""What an auction round is built from: the episode's state as the round builder's plain views.

:class:`RoundInputs` turns the floor into views (``allocators/round_builder.py`` prices them): one
:class:`TaskView` per pending task, kept while the task waits (the round builder recognises an unchanged
round by the views' identity), one :class:`BidderView` per agent, where the humans work, and the round's
measurements (:class:`Pricing`): robot plans and walks from the cell, human work times from the floor,
fatigue predictions from the humans' FMUs and, with the shield, the peaks of its admission.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.allocators.round_builder import BidderView, Pricing, TaskView

if TYPE_CHECKING:
    from fatigue_auction.twin.admission import Admission
    from fatigue_auction.twin.cell import Cell
    from fatigue_auction.twin.floor import Floor
    from fatigue_auction.twin.human import HumanFatigue


class RoundInputs:
    """The views and measurements of one episode's rounds; :meth:`start_round` gives each round its time and
    the humans' fatigue observed in its cycle (the fatigue-dependent measurements read them)."""

    def __init__(
        self, floor: Floor, cell: Cell, humans: Mapping[int, HumanFatigue], admission: Admission | None
    ) -> None:
        self._floor = floor
        self._views: dict[int, TaskView] = {}  # per pending task: its view is fixed while it waits
        self.now = 0.0  # the round's time (the shield's look-ahead starts there)
        self.fatigue: Mapping[int, float] = {}
        self.pricing = self._pricing(cell, humans, admission)

    def start_round(self, t: float, fatigue: Mapping[int, float]) -> None:
        self.now, self.fatigue = t, fatigue

    def tasks(self, pending: Sequence[int]) -> list[TaskView]:
        """The views of the ``pending`` tasks, in their order (the views of tasks no longer pending are let go)."""
        kept, views = self._views, {}
        for i in pending:
            view = kept.get(i)
            views[i] = self._view(i) if view is None else view
        self._views = views
        return list(views.values())

    def _view(self, task_id: int) -> TaskView:
        workflow = self._floor.workflow
        task, cfg = workflow.tasks[task_id], workflow.config
        tt = cfg.tasks[task.type]
        loads = tt.loads_at(task.complexity)
        return TaskView(
            id=task_id,
            human_station=tt.human_station,
            robot_station=tt.robot_station,
            product=task.product,
            order=task.id,
            ready_t=task.ready_t,
            complexity=task.complexity,
            human_s=task.human_s,
            robot_work_s=task.robot_s,
            loads=loads,
            joint_loads=cfg.joint_loads(loads) if tt.joint else None,
            joint_time=cfg.joint_time_factor,
            joint_station=self._floor.joint_station_of(task_id, AgentKind.ROBOT) if tt.joint else "",
        )

    def bidders(self, t: float) -> list[BidderView]:
        """Every agent as a bidder at time ``t``."""
        floor = self._floor
        # A task longer than the horizon, taken when idle, leaves no capacity until it nears its end.
        # A human on a break bids on nothing: no capacity, and not idle (an idle bidder may take a long task).
        return [
            BidderView(a.index, a.kind, a.slot, a.station, 0.0, False)
            if floor.resting(a)
            else BidderView(
                a.index,
                a.kind,
                a.slot,
                a.station,
                max(0.0, floor.config.horizon(a.kind) - a.remaining(t)),
                a.current is None,
            )
            for a in floor.agents
        ]

    def human_stations(self) -> list[str]:
        """Where the humans are working or heading (the robots' proximity term looks there)."""
        return [
            a.station for a in self._floor.agents if a.kind is AgentKind.HUMAN and a.current is not None and a.station
        ]

    def _pricing(self, cell: Cell, humans: Mapping[int, HumanFatigue], admission: Admission | None) -> Pricing:
        """The round's measurements; the fatigue-dependent ones read the round's ``fatigue``."""
        floor = self._floor
        agents = floor.agents
        plans: dict[tuple, tuple[float, float] | None] = {}  # from a given start the plan is fixed geometry

        def robot_plan(robot: int, station: str, work_s: float, start: str | None) -> tuple[float, float] | None:
            key = (robot, station, work_s, start)
            if key not in plans:
                if not cell.robot_can_reach(robot, station):
                    priced = None
                else:
                    plan = cell.plan_robot_task(station, work_s, start, robot=robot)
                    priced = plan.duration_s, plan.energy_j
                if start is None:  # from wherever the robot is now: not kept
                    return priced
                plans[key] = priced
            return plans[key]

        return Pricing(
            robot_plan=robot_plan,
            walk_time=lambda human, station, start: cell.plan_human_path(station, start, human=human),
            human_work=lambda index, drawn: floor.work_s(agents[index], drawn, self.fatigue[index]),
            station_distance=cell.station_distance,
            fatigue_now=lambda index: self.fatigue[index],
            predict_fatigue=lambda index, plans: humans[index].predict_many(plans),
            shield_peaks=None if admission is None else lambda index, plans: admission.peaks(index, self.now, plans),
        )
