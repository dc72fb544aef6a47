"""Shared test helpers for the winner-determination tests: hypothesis strategies and a brute-force optimum."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from fatigue_auction.allocators.instance import Bid, WDPInstance


@st.composite
def instances(
    draw,
    max_tasks: int = 8,
    max_bids: int = 20,
    capacities: bool = True,
    xor: bool = True,
    min_bids: int = 0,
    coalitions: float = 0.0,
):
    """Small instances with ties (values from a short list), capacities and xor groups; at least ``min_bids``
    bids. ``coalitions`` > 0: 2-4 agents, and about that share of the bids are coalition bids (one or more
    partners besides the lead agent); 0 draws exactly what it drew before coalitions existed."""
    n_tasks = draw(st.integers(1, max_tasks))
    n_agents = draw(st.integers(2, 4) if coalitions else st.integers(1, 3))
    value = st.one_of(st.sampled_from([1.0, 2.0, 3.0, 4.0, 6.0]), st.floats(0.01, 100.0))
    bids = []
    for _ in range(draw(st.integers(min_bids, max_bids))):
        tasks = draw(st.lists(st.integers(0, n_tasks - 1), min_size=1, max_size=min(5, n_tasks), unique=True))
        dur = draw(st.sampled_from([0.0, 1.0, 2.0, 3.0, 2.5])) if capacities else 0.0
        group = draw(st.integers(-1, 3)) if xor else -1
        agent = draw(st.integers(0, n_agents - 1))
        partners: tuple[int, ...] = ()
        if coalitions and draw(st.integers(0, 99)) < 100 * coalitions:
            others = [a for a in range(n_agents) if a != agent]
            partners = tuple(draw(st.lists(st.sampled_from(others), min_size=1, max_size=len(others), unique=True)))
        bids.append(Bid(agent, tasks, draw(value), dur, group, partners))
    caps = [draw(st.sampled_from([math.inf, 0.0, 2.0, 3.0, 5.0])) if capacities else math.inf for _ in range(n_agents)]
    return WDPInstance.from_bids(n_tasks, bids, capacities=caps)


def subset_optimum(inst: WDPInstance) -> float:
    """Best welfare over all 2^m subsets of bids, each checked from ``inst.bids()`` alone (tasks at most once,
    one winner per xor group, every agent's capacity over the winning bids that name it): shares no code with
    the instance's own feasibility checks. At most 12 bids."""
    bids = inst.bids()
    assert len(bids) <= 12
    caps = inst.capacities.tolist()
    best = 0.0
    for mask in range(1 << len(bids)):
        chosen = [b for j, b in enumerate(bids) if mask >> j & 1]
        tasks = [t for b in chosen for t in b.tasks]
        groups = [b.xor for b in chosen if b.xor >= 0]
        used = [0.0] * len(caps)
        for b in chosen:
            for a in b.agents:
                used[a] += b.duration
        if (
            len(set(tasks)) == len(tasks)
            and len(set(groups)) == len(groups)
            and all(u <= c * (1 + 1e-9) for u, c in zip(used, caps, strict=True))
        ):
            best = max(best, sum(b.value for b in chosen))
    return best


def brute_force_optimum(inst: WDPInstance) -> float:
    """Best welfare over every subset of bids (depth-first with feasibility pruning); tiny instances only."""
    best = 0.0

    def extend(start: int, chosen: list[int], value: float) -> None:
        nonlocal best
        best = max(best, value)
        for j in range(start, inst.n_bids):
            trial = [*chosen, j]
            if not inst.violations(np.array(trial)):
                extend(j + 1, trial, value + inst.values[j])

    extend(0, [], 0.0)
    return best


def random_instances(
    n: int, seed: int, n_tasks=(2, 12), n_bids=(1, 40), coalitions: float = 0.0, n_agents: int = 2
) -> list[WDPInstance]:
    """Seeded numpy instances with capacities and xor groups, for solver cross-checks. ``coalitions`` > 0:
    that share of the bids (in expectation) also names one or two partners among the ``n_agents`` agents; with
    0 (and 2 agents) the draws are the ones made before coalitions existed."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = int(rng.integers(*n_tasks))
        m = int(rng.integers(*n_bids))
        bids = []
        for _ in range(m):
            k = int(rng.integers(1, min(5, t) + 1))
            bid = Bid(
                int(rng.integers(n_agents)),
                rng.choice(t, k, replace=False).tolist(),
                float(rng.uniform(0.5, 2.0) * k),
                float(rng.uniform(0.5, 3.0)),
                int(rng.integers(-1, 4)),
            )
            if coalitions and rng.random() < coalitions:
                others = [a for a in range(n_agents) if a != bid.agent]
                size = int(rng.integers(1, min(2, len(others)) + 1))
                bid = bid._replace(partners=tuple(rng.choice(others, size, replace=False).tolist()))
            bids.append(bid)
        caps = [float(rng.choice([math.inf, 3.0, 5.0])) for _ in range(n_agents)]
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
