"""The auction's winner determination: the instance type and the allocators that solve it fast.

``ALLOCATORS`` maps a name to a function ``WDPInstance -> Allocation``; every allocator returns a feasible
allocation (no task twice, capacities and xor groups respected).
"""

from __future__ import annotations

from collections.abc import Callable

from fatigue_auction.allocators.greedy import Allocation, los, paper
from fatigue_auction.allocators.instance import Bid, InstanceError, WDPInstance
from fatigue_auction.allocators.local_search import local_search
from fatigue_auction.allocators.lp_greedy import lp_greedy

ALLOCATORS: dict[str, Callable[..., Allocation]] = {
    "paper": paper,
    "los": los,
    "local_search": local_search,
    "lp_greedy": lp_greedy,
}

__all__ = [
    "ALLOCATORS",
    "Allocation",
    "Bid",
    "InstanceError",
    "WDPInstance",
    "local_search",
    "los",
    "lp_greedy",
    "paper",
    "warm_up",
]


def warm_up() -> None:
    """Run every allocator once on a two-bid instance, so that loading the compiled kernels (numba cache)
    does not land in the first timed call."""
    inst = WDPInstance.from_bids(2, [(0, [0], 1.0), (1, [0, 1], 1.5)])
    for allocate in ALLOCATORS.values():
        allocate(inst)
