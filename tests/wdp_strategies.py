"""Shared test helpers for the winner-determination tests: hypothesis strategies and a brute-force optimum."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from fatigue_auction.allocators.instance import Bid, WDPInstance


@st.composite
def instances(draw, max_tasks: int = 8, max_bids: int = 20, capacities: bool = True, xor: bool = True,
              min_bids: int = 0):
    """Small instances with ties (values from a short list), capacities and xor groups; at least ``min_bids``
    bids."""
    n_tasks = draw(st.integers(1, max_tasks))
    n_agents = draw(st.integers(1, 3))
    value = st.one_of(st.sampled_from([1.0, 2.0, 3.0, 4.0, 6.0]), st.floats(0.01, 100.0))
    bids = []
    for _ in range(draw(st.integers(min_bids, max_bids))):
        tasks = draw(st.lists(st.integers(0, n_tasks - 1), min_size=1, max_size=min(5, n_tasks), unique=True))
        dur = draw(st.sampled_from([0.0, 1.0, 2.0, 3.0, 2.5])) if capacities else 0.0
        group = draw(st.integers(-1, 3)) if xor else -1
        bids.append(Bid(draw(st.integers(0, n_agents - 1)), tasks, draw(value), dur, group))
    caps = [draw(st.sampled_from([math.inf, 0.0, 2.0, 3.0, 5.0])) if capacities else math.inf
            for _ in range(n_agents)]
    return WDPInstance.from_bids(n_tasks, bids, capacities=caps)


def brute_force_optimum(inst: WDPInstance) -> float:
    """Best welfare over every subset of bids (depth-first with feasibility pruning); tiny instances only."""
    best = 0.0

    def extend(start: int, chosen: list[int], value: float) -> None:
        nonlocal best
        best = max(best, value)
        for j in range(start, inst.n_bids):
            trial = chosen + [j]
            if not inst.violations(np.array(trial)):
                extend(j + 1, trial, value + inst.values[j])

    extend(0, [], 0.0)
    return best


def random_instances(n: int, seed: int, n_tasks=(2, 12), n_bids=(1, 40)) -> list[WDPInstance]:
    """Seeded numpy instances with capacities and xor groups, for solver cross-checks."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = int(rng.integers(*n_tasks))
        m = int(rng.integers(*n_bids))
        bids = []
        for _ in range(m):
            k = int(rng.integers(1, min(5, t) + 1))
            bids.append(Bid(int(rng.integers(2)), rng.choice(t, k, replace=False).tolist(),
                            float(rng.uniform(0.5, 2.0) * k), float(rng.uniform(0.5, 3.0)),
                            int(rng.integers(-1, 4))))
        caps = [float(rng.choice([math.inf, 3.0, 5.0])) for _ in range(2)]
        out.append(WDPInstance.from_bids(t, bids, capacities=caps))
    return out


def recorded_cases() -> list[tuple[str, WDPInstance]]:
    """Seeded single-agent instances whose allocations (every allocator, branch and bound) were recorded from
    the code before coalition bids existed (tests/allocators/data/single_agent_allocations.json)."""
    from fatigue_auction.allocators.distributions import DISTRIBUTIONS
    from fatigue_auction.allocators.generators import cell_instance, random_instance

    cases = [(f"random_instances[{k}]", inst) for k, inst in enumerate(random_instances(150, seed=1234))]
    rng = np.random.default_rng(1235)
    for k in range(60):
        inst = cell_instance(int(rng.integers(2, 11)), int(rng.integers(5, 61)), rng, xor=bool(rng.integers(2)))
        cases.append((f"cell_instance[{k}]", inst))
    for k in range(4):
        cases.append((f"random_instance[{k}]", random_instance(60, 400, rng, weighted=bool(k % 2), n_agents=1 + k)))
    for kind in ("regions", "arbitrary", "paths", "scheduling", "matching"):
        cases.append((kind, DISTRIBUTIONS[kind](32, 200, rng).instance))
    return cases


def instance_digest(inst: WDPInstance) -> str:
    """A hash of the instance's arrays (to tell a changed generator from a changed allocator)."""
    import hashlib

    h = hashlib.sha256(repr((inst.n_tasks, inst.n_agents)).encode())
    for name in ("bid_agent", "bid_ptr", "bid_tasks", "values", "durations", "capacities", "xor_group"):
        h.update(np.ascontiguousarray(getattr(inst, name)).tobytes())
    return h.hexdigest()[:16]


def model_digest(arrays) -> str:
    """A hash of an ``oracle.model.IPArrays`` (its matrix, bounds and capacity rows)."""
    import hashlib

    h = hashlib.sha256()
    for a in (arrays.start, arrays.index, arrays.value, arrays.row_upper, arrays.capacity_agents):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]
