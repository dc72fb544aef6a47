"""The composed robot cell: what the co-simulation master calls every cycle, with nothing of PyBullet.

A :class:`Cell` holds the simulator, M robots, N humans (``agents.robots``, ``agents.humans``), the layout
and the safety monitors. The master issues *assignments* (a :class:`RobotCommand` or :class:`HumanCommand`
per agent index, once, when work starts) and calls :meth:`Cell.advance` every communication step; the cell
moves every agent, checks every robot-human distance at ``substeps`` instants inside the step and returns
a :class:`CellObservation` (``obs.robots[i]``, ``obs.humans[j]`` and the cell-wide worst case).

The package's modules, one job each:

- :mod:`.records`: commands, plans, statuses and observations (no PyBullet);
- :mod:`.scene`: the agents' bodies as the simulator shows them;
- :mod:`.separation`: the robot-human distances over a step's sub-steps (bounds, exact search);
- :mod:`.core`: the :class:`Cell` that composes them with the robots' and humans' own state
  (:class:`~fatigue_auction.twin.robot.RobotState`, :class:`~fatigue_auction.twin.human_body.HumanState`),
  and the :class:`FastPaths` switch of its shortcuts.

The records import without PyBullet; ``Cell``, ``FastPaths`` and ``SEMAPHORE_RGBA`` load the simulator on
first use (a campaign driver that only builds commands never starts a physics client).
"""

from typing import TYPE_CHECKING

from fatigue_auction.twin.cell.records import (
    CellObservation,
    HumanCommand,
    HumanStatus,
    PflPair,
    RobotCommand,
    RobotPlan,
    RobotStatus,
)

if TYPE_CHECKING:  # loaded on first use (below); the type checker sees them here
    from fatigue_auction.twin.cell.core import SEMAPHORE_RGBA, Cell, FastPaths

__all__ = [
    "SEMAPHORE_RGBA",
    "Cell",
    "CellObservation",
    "FastPaths",
    "HumanCommand",
    "HumanStatus",
    "PflPair",
    "RobotCommand",
    "RobotPlan",
    "RobotStatus",
]
_FROM_CORE = ("Cell", "FastPaths", "SEMAPHORE_RGBA")


def __getattr__(name: str) -> object:
    if name in _FROM_CORE:
        from fatigue_auction.twin.cell import core

        return getattr(core, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
