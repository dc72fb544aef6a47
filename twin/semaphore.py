"""The fatigue semaphore: its colours, and the study's thresholds that map fatigue to a colour.

One source for the colour names and their codes (0 green, 1 orange, 2 red), shared by the master, the cell's
safety monitor and the reports; light to import (no simulator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fatigue_auction.twin.scenario import require

COLOURS = ("green", "orange", "red")


@dataclass(frozen=True)
class SemaphoreConfig:
    """The scenario's [semaphore] section."""

    green_max: float
    red_min: float

    def __post_init__(self) -> None:
        require(0 < self.green_max < self.red_min < 1, "red_min", "needs 0 < green_max < red_min < 1")

    def colour(self, f: float) -> int:
        """0 green (f <= green_max), 1 orange, 2 red (f >= red_min)."""
        return 0 if f <= self.green_max else (2 if f >= self.red_min else 1)

    def colours(self, f: np.ndarray) -> np.ndarray:
        """:meth:`colour` of every value of ``f``, as int8 codes."""
        return np.where(f <= self.green_max, 0, np.where(f >= self.red_min, 2, 1)).astype(np.int8)
