"""The auction's window: at most ``[auction] window`` ready tasks enter a round, the oldest first.

A dispatcher with a long queue does not weigh every waiting task against every agent each time: it looks at
the oldest few and lets the rest wait their turn. The window is one bound over the whole cell (not per
station): the agents' commitment horizons hold only a few tasks at a time (the shift cell's five agents about
a dozen), so a cell-wide bound of a few times that keeps every agent offered work while bounding the cost of
every round, which a per-station bound would not do in a cell of many stations. Oldest means the earliest
ready time (ties: the task's release order), so a task once in the window stays there until it starts: a
newer task never displaces it.

Because a task in the window leaves it only when it starts, a round is due when a task starts while the
window holds others back (:meth:`RoundWindow.due`): the freed place goes to the oldest of the rest at once,
as the dispatcher would hand it on.

``window = 0`` (the default, in ``twin/scenarios/paper.toml``) is off: every ready task enters every round, as
before. The [auction] section holds the bid weights too (:class:`~fatigue_auction.allocators.bids.BidWeights`);
:func:`auction_section` splits the two.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from fatigue_auction.allocators.bids import BidWeights
from fatigue_auction.twin.scenario import ScenarioError, build, require

if TYPE_CHECKING:
    from fatigue_auction.twin.scenario import Scenario
    from fatigue_auction.twin.workflow import Workflow


@dataclass(frozen=True)
class WindowConfig:
    """``[auction] window``: the most ready tasks one round may price (0: no bound)."""

    window: int = 0

    def __post_init__(self) -> None:
        require(self.window >= 0, "window", "must be an integer >= 0 (0: off, every ready task enters a round)")


def auction_section(scenario: Scenario) -> tuple[BidWeights, WindowConfig]:
    """The [auction] section's bid weights and window, each checked (a bad value named by its dotted key)."""
    if "auction" not in scenario.data:
        raise ScenarioError(f"{scenario.source}: no section [auction]")
    section = dict(scenario.data["auction"])
    window = {"window": section.pop("window")} if "window" in section else {}
    where = f"{scenario.source}: auction"
    return build(BidWeights, section, where), build(WindowConfig, window, where)


class RoundWindow:
    """Which of the ready tasks enter a round (all of them with the window off)."""

    def __init__(self, config: WindowConfig, workflow: Workflow) -> None:
        self.size = config.window
        self._workflow = workflow
        self._held_back = False  # the last round's window left ready tasks out
        self._revision = -1  # the workflow's revision after that round

    def tasks(self, pending: Sequence[int]) -> list[int]:
        """The ``pending`` tasks that enter the round, in their given order: the ``size`` oldest."""
        size = self.size
        self._held_back = 0 < size < len(pending)
        self._revision = self._workflow.revision
        if not self._held_back:
            return list(pending)
        tasks = self._workflow.tasks
        oldest = sorted(pending, key=lambda i: (tasks[i].ready_t, i))[:size]
        keep = set(oldest)
        return [i for i in pending if i in keep]

    def due(self) -> bool:
        """Whether a round is due for the window alone: it held tasks back and a task has changed state since
        (one started, leaving a place for the oldest of the rest)."""
        return self._held_back and self._workflow.revision != self._revision
