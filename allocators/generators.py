"""Random winner-determination instances for tests and benchmarks (CATS distributions are in ``distributions``).

- ``random_instance``: Sandholm's "random" (price independent of size, U(0, 1)) or "weighted" (price
  U(0, |S|)) set-packing bids on uniformly drawn bundles of 1..max_bundle tasks.
- ``cell_instance``: rounds shaped like the co-simulation's: a few ready tasks, two agents (human, robot) with
  a commitment horizon, bundles of up to three tasks whose durations add up, and bundle values that are not
  additive (robot bundles gain from shared set-up, human bundles lose to fatigue).
"""

from __future__ import annotations

import numpy as np

from fatigue_auction.allocators.instance import Bid, WDPInstance


def random_instance(
    n_tasks: int, n_bids: int, rng: np.random.Generator, max_bundle: int = 5, weighted: bool = False, n_agents: int = 1
) -> WDPInstance:
    bids = []
    for _ in range(n_bids):
        k = int(rng.integers(1, min(max_bundle, n_tasks) + 1))
        tasks = rng.choice(n_tasks, size=k, replace=False).tolist()
        # U(0, 1] rather than [0, 1): values must be > 0.
        value = (1.0 - rng.random()) * (k if weighted else 1.0)
        bids.append(Bid(int(rng.integers(n_agents)), tasks, value))
    return WDPInstance.from_bids(n_tasks, bids, n_agents=n_agents)


def cell_instance(
    n_tasks: int, n_bids: int, rng: np.random.Generator, horizon: float = 25.0, xor: bool = False
) -> WDPInstance:
    """Two agents (0 human, 1 robot), task durations ~ N(10 s, 2 s) per agent, capacity ``horizon`` seconds.

    With ``xor`` each agent's bids on the same first task form an xor group (substitutable bundles).
    """
    base = rng.uniform(0.5, 1.5, size=n_tasks)  # what finishing each task is worth
    times = np.clip(rng.normal(10.0, 2.0, size=(2, n_tasks)), 4.0, None)
    bids = []
    for _ in range(n_bids):
        agent = int(rng.integers(2))
        k = int(rng.integers(1, min(3, n_tasks) + 1))
        tasks = rng.choice(n_tasks, size=k, replace=False).tolist()
        # Robot: shared set-up makes bundles superadditive; human: fatigue makes them subadditive.
        factor = (1.0 + 0.15 * (k - 1)) if agent == 1 else (1.0 - 0.1 * (k - 1))
        value = float(base[tasks].sum() * factor * rng.uniform(0.8, 1.2))
        duration = float(times[agent, tasks].sum())
        group = agent * n_tasks + tasks[0] if xor else -1
        bids.append(Bid(agent, tasks, value, duration, group))
    return WDPInstance.from_bids(n_tasks, bids, capacities=[horizon, horizon])
