"""Rule-based allocators: each pending task, oldest first, to one agent by a fixed rule.

They take plain lists: per agent and task the time the agent needs (``math.inf``: it cannot do the task), per
agent the seconds it may still take on and whether it is idle. A task goes to an agent it fits (its time
within the agent's capacity left); a task that fits nobody goes, alone, to an idle agent given nothing yet
(it uses that agent's whole capacity, as in the auction); a task no rule can place waits for the next round.

The collaborative mode enters as *pairs*: ``pairs[q] = (human, robot)`` is option ``n + q`` after the n agents,
its row of ``durations`` the time the two need together. A pair fits where the task fits both agents'
capacity left, takes it from both, and puts the task in both agents' queues.

- ``baseline`` (:mod:`.baseline`): each task type's fixed kind of agent; the one with the most capacity left;
- ``fastest``: the agent that needs the least time for it;
- ``threshold``: a human whose fatigue is below the semaphore's orange band, else a robot, else (work no robot
  can do) a tired human.

Fatigue, energy and distances are not weighed: that is what makes them the rules auctions are compared with.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

# Per task: the groups of agents to try, in order of preference (the first group where the task can go wins).
Eligible = Callable[[int], Sequence[Sequence[int]]]
# Among the agents a task can go to: the one it goes to (task, candidates, capacity left, times).
Pick = Callable[[int, list[int], list[float], list[list[float]]], int]


def most_capacity_left(i: int, candidates: list[int], left: list[float], durations: list[list[float]]) -> int:
    return max(candidates, key=lambda a: (left[a], -a))


def least_time(i: int, candidates: list[int], left: list[float], durations: list[list[float]]) -> int:
    return min(candidates, key=lambda a: (durations[a][i], -left[a], a))


def assign_in_order(
    order: Sequence[float],
    durations,
    capacity: Sequence[float],
    idle: Sequence[bool] | None,
    eligible: Eligible,
    pick: Pick,
    pairs: Sequence[tuple[int, int]] = (),
    joint: dict[int, tuple[int, int]] | None = None,
) -> dict[int, list[int]]:
    """Agent -> the positions of the tasks it is given, in the order they are to be done: each task, by
    ``order``, to ``pick``'s choice among the first group of ``eligible`` options (agents, then ``pairs``)
    where it fits (or, fitting none of a group, where an idle option has been given nothing yet). The tasks
    given to a pair are in both agents' queues and, if ``joint`` is given, recorded there (position -> pair)."""
    # Plain Python floats over the few agents and tasks of a round: the same arithmetic as numpy's, faster.
    durations = np.asarray(durations, float).tolist()
    left = [float(c) for c in capacity]
    n = len(left)
    members: list[tuple[int, ...]] = [(a,) for a in range(n)] + [tuple(p) for p in pairs]
    queues: dict[int, list[int]] = {a: [] for a in range(n)}
    for i in np.argsort(np.asarray(order, float), kind="stable").tolist():
        room = [min(left[m] for m in ms) for ms in members]  # an option's capacity left: its agents' least
        for group in eligible(i):
            candidates = [o for o in group if durations[o][i] <= room[o] + 1e-12]
            if not candidates and idle is not None:
                candidates = [
                    o
                    for o in group
                    if all(idle[m] and not queues[m] for m in members[o]) and durations[o][i] < math.inf
                ]
            if candidates:
                o = pick(i, candidates, room, durations)
                for m in members[o]:
                    queues[m].append(i)
                    left[m] = max(0.0, left[m] - durations[o][i])
                if o >= n and joint is not None:
                    human, robot = members[o]  # an option past the agents is a pair
                    joint[i] = (human, robot)
                break
    return queues


def fastest_assign(
    order: Sequence[float],
    durations,
    capacity: Sequence[float],
    idle: Sequence[bool] | None = None,
    pairs: Sequence[tuple[int, int]] = (),
    joint: dict[int, tuple[int, int]] | None = None,
) -> dict[int, list[int]]:
    """Each task to the agent, or the pair of a human and a robot together, that needs the least time for it
    (ties: the most capacity left, then the lowest index)."""
    everyone = [list(range(len(capacity) + len(pairs)))]
    return assign_in_order(order, durations, capacity, idle, lambda i: everyone, least_time, pairs, joint)


def threshold_assign(
    order: Sequence[float],
    durations,
    agent_kind: Sequence[int],
    capacity: Sequence[float],
    rested: Sequence[bool],
    idle: Sequence[bool] | None = None,
) -> dict[int, list[int]]:
    """Each task to a human (kind 0) that is ``rested`` (its fatigue below the orange band), else to a robot
    (kind 1), else to a human that is not (so that work no robot can do still gets done); within each, the one
    with the most capacity left."""
    humans = [a for a, k in enumerate(agent_kind) if k == 0]
    groups = [
        [a for a in humans if rested[a]],
        [a for a, k in enumerate(agent_kind) if k == 1],
        [a for a in humans if not rested[a]],
    ]
    return assign_in_order(order, durations, capacity, idle, lambda i: groups, most_capacity_left)
