"""The static rule-based baseline: every task type has a fixed agent kind, whatever the agents' state.

Human-centric task types go to the human, robot-centric ones to the robot (the scenario's ``baseline``
column), oldest first, each agent taking work while its commitment horizon allows (an idle agent may take a
single task longer than its horizon, alone, as in the auction). Fatigue, energy and
distances are not inputs: that is what makes it the study's static baseline.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def baseline_assign(
    task_kind: Sequence[int],
    order: Sequence[float],
    durations: np.ndarray,
    agent_kind: Sequence[int],
    capacity: Sequence[float],
    idle: Sequence[bool] | None = None,
) -> dict[int, list[int]]:
    """Queue each task on an agent of its rule kind.

    ``task_kind[i]`` is the kind (0 human, 1 robot) task i belongs to; ``durations[a, i]`` the time agent a
    needs for it; ``capacity[a]`` the seconds agent a may still take on. Among agents of the right kind the
    one with the most capacity left takes the task (ties: lowest index). Returns agent -> task positions in
    the order they are to be done. A task that fits no agent's capacity goes, alone, to an agent of its kind
    that is ``idle`` and has been given nothing yet (it uses that agent's whole capacity); tasks that fit
    nowhere stay unassigned (pending for the next round).
    """
    # Plain Python floats over the few agents and tasks of a round: the same arithmetic as numpy's, faster.
    durations = np.asarray(durations, float).tolist()
    left = [float(c) for c in capacity]
    queues: dict[int, list[int]] = {a: [] for a in range(len(agent_kind))}
    for i in np.argsort(np.asarray(order, float), kind="stable").tolist():
        own = [a for a, kind in enumerate(agent_kind) if kind == task_kind[i]]
        candidates = [a for a in own if durations[a][i] <= left[a] + 1e-12]
        if not candidates and idle is not None:
            candidates = [a for a in own if idle[a] and not queues[a] and durations[a][i] < math.inf]
        if not candidates:
            continue
        a = max(candidates, key=lambda c: (left[c], -c))
        queues[a].append(i)
        left[a] = max(0.0, left[a] - durations[a][i])
    return queues
