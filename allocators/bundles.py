"""Candidate bundles: sets of up to k pending tasks that share a station or a product.

Plain arrays in, tuples of task positions out; the twin turns each candidate into bid terms. A bundle's
tuple is in execution order (stage, then release order), which is the order an agent works through it.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np


def candidate_bundles(
    station: Sequence[int],
    product: Sequence[int],
    order: Sequence[float],
    k: int,
    group_limit: int,
) -> list[tuple[int, ...]]:
    """All singletons, plus subsets of size 2..k of each station group and each product group.

    ``order`` ranks tasks for execution and age (smaller first); a group contributes subsets of its
    ``group_limit`` first tasks only, which bounds the count at C(limit, 2) + ... + C(limit, k) per group.
    """
    n = len(station)
    if not (len(product) == len(order) == n):
        raise ValueError("station, product and order must have the same length")
    if k < 1 or group_limit < 1:
        raise ValueError("k and group_limit must be >= 1")
    rank = np.argsort(np.asarray(order, float), kind="stable")
    out: list[tuple[int, ...]] = [(int(i),) for i in rank]
    seen = set(out)
    for keys in (station, product):
        groups: dict[int, list[int]] = {}
        for i in rank:
            groups.setdefault(int(keys[i]), []).append(int(i))
        for members in groups.values():
            head = members[:group_limit]
            for size in range(2, min(k, len(head)) + 1):
                for combo in combinations(head, size):
                    if combo not in seen:
                        seen.add(combo)
                        out.append(combo)
    return out
