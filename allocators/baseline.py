"""The static rule-based baseline: every task type has a fixed agent kind, whatever the agents' state.

Human-centric task types go to the human, robot-centric ones to the robot (the scenario's ``baseline``
column), oldest first, each agent taking work while its commitment horizon allows (an idle agent may take a
single task longer than its horizon, alone, as in the auction). Fatigue, energy and
distances are not inputs: that is what makes it the study's static baseline.
"""

from __future__ import annotations

from collections.abc import Sequence

from fatigue_auction.allocators.rules import assign_in_order, most_capacity_left


def baseline_assign(
    task_kind: Sequence[int],
    order: Sequence[float],
    durations: Sequence[Sequence[float]],
    agent_kind: Sequence[int],
    capacity: Sequence[float],
    idle: Sequence[bool] | None = None,
    pairs: Sequence[tuple[int, int]] = (),
    joint: dict[int, tuple[int, int]] | None = None,
) -> dict[int, list[int]]:
    """Queue each task on an agent of its rule kind.

    ``task_kind[i]`` is the kind (0 human, 1 robot, 2 a human and a robot together: one of ``pairs``, see
    :func:`~fatigue_auction.allocators.rules.assign_in_order`) task i belongs to; ``durations[a, i]`` the time agent a
    needs for it; ``capacity[a]`` the seconds agent a may still take on. Among agents of the right kind the
    one with the most capacity left takes the task (ties: lowest index). Returns agent -> task positions in
    the order they are to be done. A task that fits no agent's capacity goes, alone, to an agent of its kind
    that is ``idle`` and has been given nothing yet (it uses that agent's whole capacity); tasks that fit
    nowhere stay unassigned (pending for the next round).
    """
    kinds = list(agent_kind)
    by_kind = {k: [a for a, kind in enumerate(kinds) if kind == k] for k in set(kinds)}
    by_kind[2] = list(range(len(kinds), len(kinds) + len(pairs)))
    return assign_in_order(
        order, durations, capacity, idle, lambda i: [by_kind.get(task_kind[i], [])], most_capacity_left, pairs, joint
    )
