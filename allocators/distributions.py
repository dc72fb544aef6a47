"""The five CATS bid distributions (Leyton-Brown, Pearson & Shoham, EC 2000), one function each.

Written from the published procedures and the reference generator's defaults (CATS 2.x): ``arbitrary`` and
``regions`` (bidders with private values growing bundles through related goods, substitutable bids tied
into an XOR group), ``paths`` (bids on cheap routes between two cities of a road network whose roads are
the goods), ``scheduling`` (contiguous time slots of one machine before a deadline, one XOR group per job)
and ``matching`` (a take-off and a landing slot at four airports). Every function takes the numbers of goods
and bids and a numpy ``Generator`` and returns a :class:`Generated`: the instance, the structure its
defining property is stated on (region graph, road network, ...) and the parameters, for the CATS header.

Deviations from the reference generator, all to keep the requested counts exact and the code small:
``regions`` keeps all ``n_goods`` goods (a grid of ceil(sqrt(n)) columns with a partial last row, where CATS
cuts to floor(sqrt(n))^2); ``matching`` requires ``n_goods`` divisible by 4 (CATS rounds down); every
distribution stops at exactly ``n_bids`` bids (CATS lets the last bidder's XOR set overshoot); dominated
bids are not removed; private values are the uniform ("upv") variant of EC 2000; ``paths`` keeps every good
its bids use (CATS also drops bids disconnected from the rest), and its goods number ``n_goods`` or a few
more (the bidder whose paths cross ``n_goods`` used roads keeps them, as in CATS).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from fatigue_auction.allocators.instance import Bid, InstanceError, WDPInstance
from fatigue_auction.allocators.jit import njit


@dataclass(frozen=True)
class Generated:
    """One generated instance with what it was generated on.

    ``structure`` holds the distribution's own objects: ``adjacency`` (regions: boolean good x good),
    ``edges`` and ``cities`` (paths: good g is the road between cities ``edges[g]``; coordinates),
    ``slots`` (matching: time slots per airport). ``params`` are the distribution's parameters.
    """

    distribution: str
    instance: WDPInstance
    params: dict[str, float]
    structure: dict[str, np.ndarray] = field(default_factory=dict)

    def comment(self, seed: int | None = None) -> str:
        """The header comment of a CATS file: distribution, size, seed and parameters."""
        lines = [
            f"CATS {self.distribution} distribution (fatigue_auction.allocators.distributions)",
            f"goods {self.instance.n_tasks}, bids {self.instance.n_bids}"
            + (f", seed {seed}" if seed is not None else ""),
        ]
        lines += [f"{k} = {v}" for k, v in self.params.items()]
        return "\n".join(lines)


# ------------------------------------------------------------------------------------ arbitrary, regions
def regions(
    n_goods: int,
    n_bids: int,
    rng: np.random.Generator,
    *,
    max_good_value: float = 100.0,
    deviation: float = 0.5,
    additional_location: float = 0.9,
    jump_prob: float = 0.05,
    additivity: float = 0.2,
    remove_neighbor: float = 0.1,
    additional_neighbor: float = 0.2,
    max_substitutable: int = 5,
    budget_factor: float = 1.5,
    resale_factor: float = 0.5,
    max_bundle: int | None = None,
) -> Generated:
    """CATS "regions": real estate on a grid; goods adjacent in the grid are related.

    Each good links to its right and lower neighbour, each link dropped with ``remove_neighbor``; with
    ``additional_neighbor`` one of the two diagonals of its square is added; the graph is redrawn until no
    good is isolated. Bundles grow through links (or, with ``jump_prob``, to a random good).
    """
    _check_counts(n_goods, n_bids)
    params = dict(
        max_good_value=max_good_value,
        deviation=deviation,
        additional_location=additional_location,
        jump_prob=jump_prob,
        additivity=additivity,
        remove_neighbor=remove_neighbor,
        additional_neighbor=additional_neighbor,
        max_substitutable=max_substitutable,
        budget_factor=budget_factor,
        resale_factor=resale_factor,
    )
    adj = region_graph(n_goods, rng, remove_neighbor, additional_neighbor)
    bids = _bidders(
        n_goods,
        n_bids,
        rng,
        adj.astype(float),
        max_good_value,
        deviation,
        additional_location,
        jump_prob,
        additivity,
        max_substitutable,
        budget_factor,
        resale_factor,
        max_bundle,
    )
    return Generated("regions", WDPInstance.from_bids(n_goods, bids), params, {"adjacency": adj})


def region_graph(
    n_goods: int, rng: np.random.Generator, remove_neighbor: float = 0.1, additional_neighbor: float = 0.2
) -> np.ndarray:
    """The regions distribution's good x good adjacency (symmetric boolean), redrawn until connected to
    at least one neighbour everywhere."""
    cols = math.ceil(math.sqrt(n_goods))
    if n_goods == 1:
        return np.zeros((1, 1), dtype=bool)

    def link(adj: np.ndarray, r: int, c: int, r2: int, c2: int) -> None:
        a, b = r * cols + c, r2 * cols + c2
        if 0 <= c < cols and 0 <= c2 < cols and 0 <= a < n_goods and 0 <= b < n_goods:
            adj[a, b] = adj[b, a] = True

    while True:
        adj = np.zeros((n_goods, n_goods), dtype=bool)
        for g in range(n_goods):
            r, c = divmod(g, cols)
            if rng.random() > remove_neighbor:
                link(adj, r, c, r + 1, c)
            if rng.random() > remove_neighbor:
                link(adj, r, c, r, c + 1)
            if rng.random() < additional_neighbor:
                if rng.integers(2) == 0:
                    link(adj, r, c, r + 1, c + 1)
                else:
                    link(adj, r + 1, c, r, c + 1)
        if adj.any(axis=1).all():
            return adj


def arbitrary(
    n_goods: int,
    n_bids: int,
    rng: np.random.Generator,
    *,
    max_good_value: float = 100.0,
    deviation: float = 0.5,
    additional_location: float = 0.9,
    additivity: float = 0.2,
    max_substitutable: int = 5,
    budget_factor: float = 1.5,
    resale_factor: float = 0.5,
    max_bundle: int | None = None,
) -> Generated:
    """CATS "arbitrary": like regions, but every pair of goods is related with a strength U(0, 1] (no jumps)."""
    _check_counts(n_goods, n_bids)
    params = dict(
        max_good_value=max_good_value,
        deviation=deviation,
        additional_location=additional_location,
        additivity=additivity,
        max_substitutable=max_substitutable,
        budget_factor=budget_factor,
        resale_factor=resale_factor,
    )
    upper = np.triu(1.0 - rng.random((n_goods, n_goods)), 1)  # U(0, 1]: no pair has zero weight
    weight = upper + upper.T
    bids = _bidders(
        n_goods,
        n_bids,
        rng,
        weight,
        max_good_value,
        deviation,
        additional_location,
        0.0,
        additivity,
        max_substitutable,
        budget_factor,
        resale_factor,
        max_bundle,
    )
    return Generated("arbitrary", WDPInstance.from_bids(n_goods, bids), params, {"weight": weight})


def _bidders(
    n,
    n_bids,
    rng,
    weight,
    max_good_value,
    deviation,
    additional_location,
    jump_prob,
    additivity,
    max_substitutable,
    budget_factor,
    resale_factor,
    max_bundle,
) -> list[Bid]:
    """The bidder loop of regions and arbitrary.

    Common values c ~ U(1, max_good_value) per good. Each bidder draws private values
    p ~ U(-deviation, deviation) * max_good_value; its preference for good g is proportional to
    p_g + deviation * max_good_value. A first good is drawn by preference, then while U(0, 1) <=
    additional_location one more good joins: a random one (``jump_prob``), else one drawn with probability
    proportional to preference times its summed relation to the bundle. Price = sum(c + p) + |B|^(1 +
    additivity) (a bidder whose price is <= 0 draws again). Substitutable bids start from each good of the
    bundle and grow to its size; they are valid when priced in [0, budget_factor * price] with common value
    >= resale_factor * the bundle's; the best ``max_substitutable`` distinct valid ones join the bundle in an
    XOR group. ``max_bundle`` (not part of CATS) caps bundle growth.
    """
    common = rng.uniform(1.0, max_good_value, size=n)
    cap = n if max_bundle is None else min(n, max_bundle)
    bids: list[Bid] = []
    group = 0
    while len(bids) < n_bids:
        private = (rng.random(n) * 2.0 - 1.0) * deviation * max_good_value
        pref = private + deviation * max_good_value
        pref = pref / pref.sum()
        first = _grow([_draw(pref, rng)], None, weight, pref, rng, additional_location, jump_prob, cap)
        value = _price(first, common, private, additivity)
        if value <= 0:
            continue
        budget = budget_factor * value
        min_resale = resale_factor * common[first].sum()
        key = sorted(first)
        subs = []
        for start in first:
            b = _grow([start], len(first), weight, pref, rng, additional_location, jump_prob, cap)
            subs.append((_price(b, common, private, additivity), sorted(b)))
        subs.sort(key=lambda s: -s[0])  # most competitive first (a stable sort, as CATS's qsort intends)
        offer = [(key, value)]
        seen: list[list[int]] = []
        for v, b in subs:
            if len(offer) > max_substitutable:
                break
            valid = 0 <= v <= budget and common[b].sum() >= min_resale and b != key
            if valid and b not in seen:
                offer.append((b, v))
            seen.append(b)
        offer = offer[: n_bids - len(bids)]
        xor = group if len(offer) > 1 else -1
        group += len(offer) > 1
        bids += [Bid(0, b, float(v), 0.0, xor) for b, v in offer]
    return bids


def _price(bundle: list[int], common: np.ndarray, private: np.ndarray, additivity: float) -> float:
    return float(common[bundle].sum() + private[bundle].sum() + len(bundle) ** (1.0 + additivity))


def _draw(p: np.ndarray, rng: np.random.Generator) -> int:
    """An index drawn with probability proportional to ``p`` (>= 0, positive sum)."""
    c = np.cumsum(p)
    return int(min(np.searchsorted(c, rng.random() * c[-1], side="right"), p.size - 1))


def _grow(
    bundle: list[int], size: int | None, weight, pref, rng, additional_location, jump_prob, cap: int
) -> list[int]:
    """Grow ``bundle`` to ``size`` goods if given, else while U(0, 1) <= additional_location; stop early
    when no related good is left (where CATS would loop for ever) or at ``cap`` goods."""
    items = np.empty(pref.size, np.int64)
    items[: len(bundle)] = bundle
    count = _grow_kernel(
        items, len(bundle), -1 if size is None else size, weight, pref, rng, additional_location, jump_prob, cap
    )
    return items[:count].tolist()


@njit(cache=True)
def _grow_kernel(items, count, size, weight, pref, rng, additional_location, jump_prob, cap):
    # Compiled: bundle growth is the generator's inner loop (about 200 additions per bidder on 1000 goods).
    # numba draws from the same Generator, so results do not depend on whether this is compiled.
    n = pref.size
    inside = np.zeros(n, np.bool_)
    affinity = np.zeros(n)
    for i in range(count):
        inside[items[i]] = True
        affinity += weight[items[i]]
    while True:
        if size >= 0:
            if count >= size:
                break
        elif rng.random() > additional_location:
            break
        if count >= cap:
            break
        g = -1
        if rng.random() < jump_prob:
            k = int(rng.random() * (n - count))  # the k-th good outside the bundle
            for h in range(n):
                if not inside[h]:
                    if k == 0:
                        g = h
                        break
                    k -= 1
        else:
            total = 0.0
            for h in range(n):
                if not inside[h]:
                    total += affinity[h] * pref[h]
            if total <= 0.0:
                break
            r = rng.random() * total
            acc = 0.0
            for h in range(n):
                if not inside[h] and affinity[h] * pref[h] > 0.0:
                    acc += affinity[h] * pref[h]
                    g = h
                    if acc > r:
                        break
        items[count] = g
        count += 1
        inside[g] = True
        affinity += weight[g]
    return count


# ------------------------------------------------------------------------------------------------ paths
def paths(
    n_goods: int,
    n_bids: int,
    rng: np.random.Generator,
    *,
    initial_connections: int = 2,
    edge_density: float = 3.0,
    building_penalty: float = 1.7,
    shipping_cost_factor: float = 1.5,
    max_bid_set_size: int = 5,
) -> Generated:
    """CATS "paths" (2.x): bids for shipping routes through a road network; the roads are the goods.

    Cities lie uniformly in the unit square, ``int(1.2 * n_goods / edge_density)`` of them. Roads join each
    city to its ``initial_connections`` nearest ones, then random pairs of cities until there are
    ``edge_density`` roads per city (more cities if that stalls or leaves the network disconnected). CATS
    2.x builds each road along the cheapest route with every leg priced at ``building_penalty`` times its
    length, which is the direct road itself, so the penalty changes nothing there either; it is kept as a
    recorded parameter.
    A bidder ships between two random cities; its value for a route is d * distance - route length,
    d ~ U(1, shipping_cost_factor); it bids on its ``max_bid_set_size`` cheapest simple routes of positive
    value, in an XOR group. Once bids use ``n_goods`` roads the unused roads are removed; a network whose
    bids reach ``n_bids`` before that is rebuilt with one more city.
    """
    _check_counts(n_goods, n_bids)
    params = dict(
        initial_connections=initial_connections,
        edge_density=edge_density,
        building_penalty=building_penalty,
        shipping_cost_factor=shipping_cost_factor,
        max_bid_set_size=max_bid_set_size,
    )
    n_cities = max(initial_connections + 1, int(1.2 * n_goods / edge_density))
    while True:
        net = _road_network(n_cities, rng, initial_connections, edge_density)
        if net is None:
            n_cities += 1
            continue
        xy, edges = net
        out = _path_bids(xy, edges, n_goods, n_bids, rng, shipping_cost_factor, max_bid_set_size)
        if out is None:
            n_cities += 1
            continue
        bids, used = out
        # Goods are the used roads, numbered in the order they were built.
        relabel = np.full(len(edges), -1, np.int64)
        relabel[used] = np.arange(used.size)
        bids = [Bid(0, relabel[b.tasks].tolist(), b.value, 0.0, b.xor) for b in bids]
        inst = WDPInstance.from_bids(int(used.size), bids)
        return Generated("paths", inst, params, {"cities": xy, "edges": np.asarray(edges)[used]})


def _road_network(n_cities, rng, initial_connections, edge_density):
    """City coordinates and the roads (city pairs, in build order), or None when building stalls or the
    network is not connected."""
    xy = rng.random((n_cities, 2))
    dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    built = np.zeros((n_cities, n_cities), dtype=bool)
    edges: list[tuple[int, int]] = []

    def build(a: int, b: int) -> bool:
        if built[a, b]:
            return False
        built[a, b] = built[b, a] = True
        edges.append((min(a, b), max(a, b)))
        return True

    for c in range(n_cities):
        order = np.argsort(dist[c], kind="stable")
        for other in order[order != c][:initial_connections]:
            build(c, int(other))
    idle = 0
    while len(edges) < n_cities * edge_density:
        a = int(rng.integers(n_cities))
        b = int(rng.integers(n_cities - 1))
        b += b >= a
        idle = 0 if build(a, b) else idle + 1
        if idle > n_cities:
            return None
    if connected_components(csr_matrix(built), directed=False)[0] != 1:
        return None
    return xy, edges


def _path_bids(xy, edges, n_goods, n_bids, rng, shipping_cost_factor, max_bid_set_size):
    """The bidders of ``paths`` on one network: (bids with road indices, used roads) or None (too many bids
    before ``n_goods`` roads were used)."""
    n_cities = xy.shape[0]
    e = np.asarray(edges, np.int64)
    alive = np.ones(len(edges), dtype=bool)
    in_bid = np.zeros(len(edges), dtype=bool)
    pruned = False
    bids: list[Bid] = []
    group = 0
    adj = _adjacency(n_cities, e, alive)
    while len(bids) < n_bids:
        a = int(rng.integers(n_cities))
        b = int(rng.integers(n_cities - 1))
        b += b >= a
        maxcost = (1.0 + rng.random() * (shipping_cost_factor - 1.0)) * float(np.hypot(*(xy[a] - xy[b])))
        ptr, nbr, road = adj
        found, costs, routes, lengths = _cheapest_paths(ptr, nbr, xy, a, b, maxcost, max_bid_set_size)
        offer = []
        for i in range(found):
            goods = road[routes[i, : lengths[i]]].tolist()
            offer.append((goods, maxcost - costs[i]))
            in_bid[goods] = True
            if not pruned and in_bid.sum() >= n_goods:
                break  # CATS stops this bidder's set here: the goods it needs are in bids
        offer = offer[: n_bids - len(bids)]
        xor = group if len(offer) > 1 else -1
        group += len(offer) > 1
        bids += [Bid(0, g, float(v), 0.0, xor) for g, v in offer]
        if not pruned and in_bid.sum() >= n_goods:
            alive = in_bid.copy()
            adj = _adjacency(n_cities, e, alive)
            pruned = True
    if not pruned:
        return None
    return bids, np.flatnonzero(in_bid)


def _adjacency(n_cities: int, e: np.ndarray, alive: np.ndarray):
    """CSR adjacency of the live roads: (ptr, neighbour, length, road index)."""
    idx = np.flatnonzero(alive)
    src = np.concatenate([e[idx, 0], e[idx, 1]])
    dst = np.concatenate([e[idx, 1], e[idx, 0]])
    road = np.concatenate([idx, idx])
    order = np.argsort(src, kind="stable")
    ptr = np.zeros(n_cities + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n_cities), out=ptr[1:])
    return ptr, dst[order], road[order]


@njit(cache=True)
def _cheapest_paths(ptr, nbr, xy, src, dst, maxcost, k):
    """The up to ``k`` cheapest simple paths src -> dst of length < ``maxcost`` (depth-first, pruned by the
    straight-line distance to ``dst``, neighbours tried nearest to ``dst`` first, as CATS does): (count,
    costs, the adjacency positions each path runs along, their numbers of roads), cheapest first."""
    n = ptr.size - 1
    length = np.empty(nbr.size)
    for u in range(n):
        for p in range(ptr[u], ptr[u + 1]):
            v = nbr[p]
            length[p] = np.sqrt((xy[u, 0] - xy[v, 0]) ** 2 + (xy[u, 1] - xy[v, 1]) ** 2)
    to_dst = np.empty(n)
    for v in range(n):
        to_dst[v] = np.sqrt((xy[v, 0] - xy[dst, 0]) ** 2 + (xy[v, 1] - xy[dst, 1]) ** 2)
    # Per-node neighbour order by distance to the destination (exploration order only).
    order = np.empty(nbr.size, np.int64)
    for u in range(n):
        seg = np.arange(ptr[u], ptr[u + 1])
        keys = np.empty(seg.size)
        for i in range(seg.size):
            keys[i] = to_dst[nbr[seg[i]]]
        order[ptr[u] : ptr[u + 1]] = seg[np.argsort(keys)]
    costs = np.full(k, np.inf)
    routes = np.zeros((k, n), np.int64)
    lengths = np.zeros(k, np.int64)
    found = 0
    bound = maxcost
    path = np.empty(n, np.int64)
    via = np.empty(n, np.int64)  # via[d]: adjacency position of the road into path[d]
    nxt = np.empty(n, np.int64)
    cost = np.empty(n)
    on = np.zeros(n, np.bool_)
    depth = 0
    path[0] = src
    cost[0] = 0.0
    nxt[0] = ptr[src]
    on[src] = True
    while depth >= 0:
        u = path[depth]
        if nxt[depth] >= ptr[u + 1]:
            on[u] = False
            depth -= 1
            continue
        p = order[nxt[depth]]
        nxt[depth] += 1
        v = nbr[p]
        c = cost[depth] + length[p]
        if on[v] or c + to_dst[v] >= bound:
            continue
        if v == dst:
            # Insert into the sorted top-k.
            j = found if found < k else k - 1
            if found < k:
                found += 1
            while j > 0 and costs[j - 1] > c:
                costs[j] = costs[j - 1]
                routes[j] = routes[j - 1]
                lengths[j] = lengths[j - 1]
                j -= 1
            costs[j] = c
            routes[j, :depth] = via[1 : depth + 1]
            routes[j, depth] = p
            lengths[j] = depth + 1
            if found == k:
                bound = costs[k - 1]
            continue
        depth += 1
        path[depth] = v
        via[depth] = p
        cost[depth] = c
        nxt[depth] = ptr[v]
        on[v] = True
    return found, costs, routes, lengths


# ------------------------------------------------------------------------------------------- scheduling
def scheduling(
    n_goods: int,
    n_bids: int,
    rng: np.random.Generator,
    *,
    max_length: int = 10,
    deviation: float = 0.5,
    prob_additional_deadline: float = 0.7,
    additivity: float = 0.2,
) -> Generated:
    """CATS "scheduling": goods are the time slots of one machine; each bidder has a job of length l ~
    U{1..max_length} and a first deadline d1 ~ U{l-1..n-1}; it bids, in one XOR group, on every run of l
    contiguous slots ending by a deadline, worth dev * l^(1 + additivity) * d1 / deadline (times from 1; dev ~ U(1 -
    deviation, 1 + deviation)); with ``prob_additional_deadline`` a later deadline adds the runs that end
    after the last one (each run is bid once, at its earliest deadline)."""
    _check_counts(n_goods, n_bids)
    params = dict(
        max_length=max_length,
        deviation=deviation,
        prob_additional_deadline=prob_additional_deadline,
        additivity=additivity,
    )
    max_length = min(max_length, n_goods)
    bids: list[Bid] = []
    group = 0
    while len(bids) < n_bids:
        length = 1 + int(rng.integers(max_length))
        d1 = length - 1 + int(rng.integers(n_goods - length + 1))
        dev = 1.0 - deviation + 2.0 * rng.random() * deviation
        offer = []
        last, deadline = -1, d1
        while True:
            for end in range(max(last + 1, length - 1), deadline + 1):
                # Times count from 1 in the ratio (CATS's 0-based d1 / deadline is 0 / 0 for d1 = 0).
                value = dev * length ** (1 + additivity) * (d1 + 1) / (deadline + 1)
                offer.append((list(range(end - length + 1, end + 1)), value))
            last = deadline
            if last == n_goods - 1:
                break
            deadline = last + 1 + int(rng.integers(n_goods - last - 1))
            if rng.random() > prob_additional_deadline:
                break
        offer = offer[: n_bids - len(bids)]
        xor = group if len(offer) > 1 else -1
        group += len(offer) > 1
        bids += [Bid(0, g, float(v), 0.0, xor) for g, v in offer]
    return Generated("scheduling", WDPInstance.from_bids(n_goods, bids), params)


# --------------------------------------------------------------------------------------------- matching
# The four airports of the FAA take-off and landing slot application (longitude, latitude): Chicago O'Hare,
# Washington National, New York JFK and LaGuardia. No flights between the two New York airports.
AIRPORTS = np.array([[-87.75, 41.98333333], [-77.03333333, 38.85], [-73.783333, 40.65], [-73.8666666, 40.76666666]])
NO_FLIGHT = {(2, 3), (3, 2)}
MAX_LONGEST_FLIGHT = 10


def matching(
    n_goods: int,
    n_bids: int,
    rng: np.random.Generator,
    *,
    max_airport_price: float = 5.0,
    deviation: float = 0.5,
    early_takeoff_deviation: int = 1,
    late_takeoff_deviation: int = 2,
    late_land_deviation: int = 2,
    delay_coeff: float = 0.9,
    amount_late_coeff: float = 0.75,
) -> Generated:
    """CATS "matching": airport take-off and landing slots; good (t - 1) * 4 + a is slot t (1..n/4) at
    airport a. Each airport has a cost U(0, max_airport_price). A bidder flies between two airports; its
    flight takes the longest flight (min(10, slots - 1)) scaled by the distance over the longest distance,
    rounded; it wants to leave at start ~ U{1..slots - length}. It bids, in one XOR group, on every take-off
    in [start - early_takeoff_deviation, start + late_takeoff_deviation] with every landing from take-off +
    length to start + length + late_land_deviation, worth dev * (cost_a + cost_b) * delay_coeff^delay *
    amount_late_coeff^late (delay: flight time beyond the length; late: landing after start + length).
    CATS 2.x computes ``late`` with min(., 0), so an early landing gains; the published max(., 0) is used here.
    """
    _check_counts(n_goods, n_bids)
    if n_goods % 4:
        raise InstanceError(f"matching: goods must be a multiple of the 4 airports, got {n_goods}")
    params = dict(
        max_airport_price=max_airport_price,
        deviation=deviation,
        early_takeoff_deviation=early_takeoff_deviation,
        late_takeoff_deviation=late_takeoff_deviation,
        late_land_deviation=late_land_deviation,
        delay_coeff=delay_coeff,
        amount_late_coeff=amount_late_coeff,
    )
    slots = n_goods // 4
    if slots < 2:
        raise InstanceError(f"matching: needs at least 2 time slots (8 goods), got {n_goods} goods")
    dist = np.hypot(*(AIRPORTS[:, None, :] - AIRPORTS[None, :, :]).transpose(2, 0, 1))
    max_l = max(dist[i, j] for i in range(4) for j in range(i + 1, 4) if (i, j) not in NO_FLIGHT)
    cost = rng.random(4) * max_airport_price
    longest = min(MAX_LONGEST_FLIGHT, slots - 1)
    bids: list[Bid] = []
    group = 0
    while len(bids) < n_bids:
        while True:
            a, b = int(rng.integers(4)), int(rng.integers(4))
            if a != b and (a, b) not in NO_FLIGHT:
                break
        flight = math.floor(longest * dist[a, b] / max_l + 0.5)
        start = 1 if slots == flight else 1 + int(rng.integers(slots - flight))
        dev = 1.0 - deviation + 2.0 * rng.random() * deviation
        offer = []
        for takeoff in range(max(1, start - early_takeoff_deviation), min(slots, start + late_takeoff_deviation) + 1):
            for land in range(takeoff + flight, min(start + flight + late_land_deviation, slots) + 1):
                late = max(land - (start + flight), 0)
                delay = max(land - takeoff - flight, 0)
                value = dev * (cost[a] + cost[b]) * delay_coeff**delay * amount_late_coeff**late
                offer.append(([(takeoff - 1) * 4 + a, (land - 1) * 4 + b], value))
        offer = [(g, v) for g, v in offer if v > 0][: n_bids - len(bids)]
        xor = group if len(offer) > 1 else -1
        group += len(offer) > 1
        bids += [Bid(0, g, float(v), 0.0, xor) for g, v in offer]
    return Generated("matching", WDPInstance.from_bids(n_goods, bids), params, {"slots": np.array(slots)})


# ------------------------------------------------------------------------------------------------ access
DISTRIBUTIONS: dict[str, Callable[..., Generated]] = {
    "arbitrary": arbitrary,
    "regions": regions,
    "paths": paths,
    "scheduling": scheduling,
    "matching": matching,
}

_SPEC = re.compile(r"^(?P<dist>[a-z]+):(?P<goods>\d+)x(?P<bids>\d+)$")


def parse_spec(spec: str) -> tuple[str, int, int]:
    """``"regions:100x1000"`` -> ("regions", 100, 1000); ValueError naming the problem otherwise."""
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"expected DIST:GOODSxBIDS (e.g. regions:100x1000), got {spec!r}")
    if m["dist"] not in DISTRIBUTIONS:
        raise ValueError(f"unknown distribution {m['dist']!r}; choose from {', '.join(DISTRIBUTIONS)}")
    goods, bids = int(m["goods"]), int(m["bids"])
    if goods < 1 or bids < 1:
        raise ValueError(f"goods and bids must be >= 1, got {spec!r}")
    return m["dist"], goods, bids


def _check_counts(n_goods: int, n_bids: int) -> None:
    if n_goods < 2 or n_bids < 1:
        raise InstanceError(f"need at least 2 goods and 1 bid, got {n_goods} goods and {n_bids} bids")
