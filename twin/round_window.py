"""The auction's window: at most ``[auction] window`` ready tasks enter a round, the oldest first.

A dispatcher with a long queue does not weigh every waiting task against every agent each time: it looks at
the oldest few and lets the rest wait their turn. ``window_scope`` says over what: ``"cell"``, the oldest
``window`` tasks of the whole cell (a round never prices more); ``"station"``, the oldest ``window`` of each
station (a task's station: its human station, else its robot station), as a dispatcher hands each workstation
the head of its own queue, so that every station keeps work on offer (a round then prices at most ``window``
times the stations). Oldest means the earliest ready time (ties: the task's release order), so a task once in
the window stays there until it starts: a newer task never displaces it.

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
from typing import TYPE_CHECKING, Literal

from fatigue_auction.allocators.bids import BidWeights
from fatigue_auction.twin.scenario import ScenarioError, build, require

if TYPE_CHECKING:
    from fatigue_auction.twin.scenario import Scenario
    from fatigue_auction.twin.workflow import Workflow


@dataclass(frozen=True)
class WindowConfig:
    """``[auction] window``: the most ready tasks one round may price (0: no bound), in the whole cell or per
    station (``window_scope``)."""

    window: int = 0
    window_scope: Literal["cell", "station"] = "cell"

    def __post_init__(self) -> None:
        require(self.window >= 0, "window", "must be an integer >= 0 (0: off, every ready task enters a round)")
        require(self.window_scope in ("cell", "station"), "window_scope", 'must be "cell" or "station"')


def auction_section(scenario: Scenario) -> tuple[BidWeights, WindowConfig]:
    """The [auction] section's bid weights and window, each checked (a bad value named by its dotted key)."""
    if "auction" not in scenario.data:
        raise ScenarioError(f"{scenario.source}: no section [auction]")
    section = dict(scenario.data["auction"])
    window = {key: section.pop(key) for key in ("window", "window_scope") if key in section}
    where = f"{scenario.source}: auction"
    return build(BidWeights, section, where), build(WindowConfig, window, where)


class RoundWindow:
    """Which of the ready tasks enter a round (all of them with the window off)."""

    def __init__(self, config: WindowConfig, workflow: Workflow) -> None:
        self.size, self._per_station = config.window, config.window_scope == "station"
        self._workflow = workflow
        # per task type, the station it is done at (the scope "station" groups by it)
        self._station = {name: tt.human_station or tt.robot_station for name, tt in workflow.config.tasks.items()}
        self._held_back = False  # the last round's window left ready tasks out
        self._revision = -1  # the workflow's revision after that round

    def tasks(self, pending: Sequence[int]) -> list[int]:
        """The ``pending`` tasks that enter the round, in their given order: the ``size`` oldest."""
        size = self.size
        self._revision = self._workflow.revision
        self._held_back = 0 < size < len(pending)
        if not self._held_back:
            return list(pending)
        tasks = self._workflow.tasks
        oldest = sorted(pending, key=lambda i: (tasks[i].ready_t, i))
        if not self._per_station:
            keep = set(oldest[:size])
        else:
            taken: dict[str, int] = {}  # per station, its tasks in the window so far
            keep = set()
            for i in oldest:
                station = self._station[tasks[i].type]
                if taken.get(station, 0) < size:
                    taken[station] = taken.get(station, 0) + 1
                    keep.add(i)
            self._held_back = len(keep) < len(pending)
        return [i for i in pending if i in keep]

    def due(self) -> bool:
        """Whether a round is due for the window alone: it held tasks back and a task has changed state since
        (one started, leaving a place for the oldest of the rest)."""
        return self._held_back and self._workflow.revision != self._revision
