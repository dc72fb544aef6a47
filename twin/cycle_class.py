"""A cycle's safety verdict: the five classes and their order, light to import (no simulator).

The cell's safety monitor classifies every cycle, the episode log stores the class as its code (the index in
:data:`CYCLE_CLASSES`; the first four are the codes of speed and separation monitoring, mildest first, and
``intended_contact`` came later, so it is last) and the metrics count the codes. ``intended_contact``: the
partners of a running joint task in contact, the robot at or below its power-and-force-limiting speed cap
(ISO/TS 15066 Annex A), and nothing worse; a contact above the cap, or any other human-robot contact, is a
``collision``.
"""

from __future__ import annotations

from typing import Literal

# Touching within this gap counts as contact: PyBullet's primitive distances are exact to ~1e-7 m, so
# "exactly touching" reads back as a few 1e-8 either side of zero. (Here, light to import, for the metrics.)
CONTACT_TOLERANCE_M = 1e-6

CycleClass = Literal["safe", "throttled", "separation_violation", "collision", "intended_contact"]
CYCLE_CLASSES: tuple[CycleClass, ...] = ("safe", "throttled", "separation_violation", "collision", "intended_contact")
# Worst first: which verdict a cycle of several robots (or a robot with a partner and other humans) takes.
SEVERITY: tuple[CycleClass, ...] = ("collision", "separation_violation", "intended_contact", "throttled", "safe")
