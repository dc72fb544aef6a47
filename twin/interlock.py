"""The station interlock's geometry: which places are too close to be worked at once.

A robot pose and a human station conflict when the robot's tool point there is within
``agents.station_interlock_m`` of the station's work point; two robot poses clash when their tool points are
(the cell monitors robot-human separation, not robot-robot contact). The floor (:mod:`.floor`) asks these
two questions of the places its agents work, stand or come from; how close is too close is answered here
only, from the layout's station points.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fatigue_auction.twin.layout import HOME

if TYPE_CHECKING:
    from fatigue_auction.twin.cell import Cell


class StationInterlock:
    """The interlock of one cell, with its distances kept per pair (the layout does not move)."""

    def __init__(self, cell: Cell, distance_m: float) -> None:
        self._cell, self.distance_m = cell, distance_m
        self._distance: dict[tuple[str, str], float] = {}

    def conflict(self, robot_station: str | None, human_station: str | None) -> bool:
        """A robot pose and a human station too close to be worked at once."""
        if not robot_station or robot_station == HOME or not human_station:
            return False
        key = (robot_station, human_station)
        if key not in self._distance:
            self._distance[key] = self._cell.station_distance(robot_station, human_station)
        return self._distance[key] < self.distance_m

    def robots_clash(self, a: str | None, b: str | None) -> bool:
        """Two robot poses too close for two arms at once."""
        if not a or not b or HOME in (a, b):
            return False
        if a == b:
            return True
        layout = self._cell.layout
        return math.dist(layout.robot_station(a).tool, layout.robot_station(b).tool) < self.distance_m
