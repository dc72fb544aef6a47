"""A cycle's safety verdict: the four classes and their order, light to import (no simulator).

The cell's safety monitor classifies every cycle, the episode log stores the class as its code (the index in
:data:`CYCLE_CLASSES`, mildest first) and the metrics count the codes.
"""

from __future__ import annotations

from typing import Literal

CycleClass = Literal["safe", "throttled", "separation_violation", "collision"]
CYCLE_CLASSES: tuple[CycleClass, ...] = ("safe", "throttled", "separation_violation", "collision")  # mildest first
SEVERITY: tuple[CycleClass, ...] = tuple(reversed(CYCLE_CLASSES))  # worst first
