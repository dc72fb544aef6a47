"""Algorithm 1 taken literally, for tests only: after each pick, rescan all bids for the best admissible one.

O(m^2). It shares no code with the fast path beyond the instance arrays, so agreement between the two is
evidence, not tautology.
"""

from __future__ import annotations

import math

import numpy as np

from fatigue_auction.allocators.instance import WDPInstance


def literal_greedy(inst: WDPInstance, score=lambda value, size: value / size) -> np.ndarray:
    """Winning bids (ascending) of "while an admissible bundle exists, take the one with the best score"."""
    taken_tasks: set[int] = set()
    used = [0.0] * inst.n_agents
    closed_groups: set[int] = set()
    winners: list[int] = []
    while True:
        best, best_score = -1, -math.inf
        for j in range(inst.n_bids):
            tasks = inst.bundle(j).tolist()
            g = int(inst.xor_group[j])
            if j in winners or taken_tasks.intersection(tasks) or g in closed_groups:
                continue
            # A coalition bid must fit every agent it names.
            if any(used[a] + inst.durations[j] > inst.capacities[a] for a in inst.agents_of(j).tolist()):
                continue
            s = score(inst.values[j], len(tasks))
            if s > best_score:  # strict: ties keep the lower index
                best, best_score = j, s
        if best < 0:
            return np.array(sorted(winners), dtype=np.int64)
        winners.append(best)
        taken_tasks.update(inst.bundle(best).tolist())
        for a in inst.agents_of(best).tolist():
            used[a] += inst.durations[best]
        if inst.xor_group[best] >= 0:
            closed_groups.add(int(inst.xor_group[best]))
