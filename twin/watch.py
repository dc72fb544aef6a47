"""Watching an episode (``--gui``): after every cycle (or still span) the window shows what every agent does,
and the run waits for the wall clock to reach the simulated time.

:class:`Watch` fills one :class:`~fatigue_auction.twin.cell.viewer.AgentView` per agent from the floor, the
cell's last observation and the humans' fatigue, and hands them to the viewer (camera, labels and texts,
``twin/cell/viewer.py``); the pacer (``twin/pacer.py``) holds the pace a person can follow. Both load only
here, when a watched episode opens: an episode without ``--gui`` imports neither.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.semaphore import COLOURS, SemaphoreConfig

if TYPE_CHECKING:
    from fatigue_auction.twin.cell import Cell
    from fatigue_auction.twin.floor import Floor
    from fatigue_auction.twin.human import HumanFatigue


class Watch:
    """The window of a watched episode in ``cell`` (opened with ``gui``), paced at ``speed`` x real time."""

    def __init__(self, cell: Cell, semaphore: SemaphoreConfig, speed: float) -> None:
        from fatigue_auction.twin.cell.viewer import Viewer
        from fatigue_auction.twin.pacer import Pacer

        self._cell, self._semaphore = cell, semaphore
        self._viewer, self._pacer = Viewer(cell.sim, cell.layout), Pacer(speed)
        self._viewer.start()

    def show(self, t: float, floor: Floor, humans: Mapping[int, HumanFatigue]) -> None:
        """Hand the viewer what every agent does at simulated time ``t`` (the end of a cycle), then let the
        pacer hold the run until the wall clock reaches ``t``."""
        from fatigue_auction.twin.cell.viewer import Activity, AgentView

        obs, views = floor.obs, []
        for a in floor.agents:
            fatigue: float | None = None
            colour: str | None = None
            if a.kind is AgentKind.HUMAN:
                status = obs.humans[a.slot]
                travelling, position, station = status.walking, status.position, status.station
                fatigue = humans[a.index].fatigue
                colour = COLOURS[self._semaphore.colour(fatigue)]
            else:
                travelling = self._cell.robot_states[a.slot].travelling  # (moving: False while SSM holds it)
                position, station = self._cell.layout.robot_bases[a.slot], obs.robots[a.slot].station
            task = floor.workflow.tasks[a.current] if a.current is not None else None
            activity: Activity = "travelling" if travelling else ("working" if task is not None else "idle")
            views.append(
                AgentView(
                    a.id,
                    a.kind.value,
                    activity,
                    station or a.station,
                    a.current,
                    task.type if task is not None else None,
                    fatigue,
                    colour,
                    (position[0], position[1], position[2]),
                    len(a.queue),
                )
            )
        self._viewer.show(views)
        self._pacer.pace(t)
