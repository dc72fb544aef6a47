"""The five CATS distributions: each one's defining property, bid and good counts, seeding, CATS files."""

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from fatigue_auction.allocators.cats import format_cats, parse_cats
from fatigue_auction.allocators.distributions import (
    AIRPORTS,
    DISTRIBUTIONS,
    NO_FLIGHT,
    arbitrary,
    matching,
    parse_spec,
    paths,
    regions,
    scheduling,
)
from fatigue_auction.allocators.instance import InstanceError


def groups(inst):
    return [np.flatnonzero(inst.xor_group == g) for g in range(inst.n_groups)]


@pytest.mark.parametrize("name", list(DISTRIBUTIONS))
@pytest.mark.parametrize("goods, bids", [(20, 100), (48, 300)])
def test_counts_seeding_and_cats_round_trip(name, goods, bids):
    a = DISTRIBUTIONS[name](goods, bids, np.random.default_rng(5))
    b = DISTRIBUTIONS[name](goods, bids, np.random.default_rng(5))
    inst = a.instance
    assert a.distribution == name and inst.n_bids == bids
    if name == "paths":
        # Goods are the roads the bids use: n_goods, or a few more from the bidder that crossed n_goods.
        assert goods <= inst.n_tasks <= goods + 30
    else:
        assert inst.n_tasks == goods
    assert np.bincount(inst.bid_tasks, minlength=inst.n_tasks).min() >= (1 if name == "paths" else 0)
    text = format_cats(inst, a.comment(seed=5))
    assert text == format_cats(b.instance, b.comment(seed=5))  # same seed, same file
    assert "%!" not in text and f"dummy {inst.n_groups}" in text  # a plain CATS file, XOR by dummy goods
    back = parse_cats(text)
    assert np.array_equal(back.xor_group, inst.xor_group) and np.array_equal(back.values, inst.values)
    assert inst.n_groups > 0
    assert all(g.size >= 2 for g in groups(inst))  # a dummy good only where a bidder has substitutes
    other = DISTRIBUTIONS[name](goods, bids, np.random.default_rng(6)).instance
    assert not (other.values.size == inst.values.size and np.array_equal(other.values, inst.values))


def test_regions_bundles_are_connected_in_the_region_graph():
    g = regions(64, 400, np.random.default_rng(9), jump_prob=0.0)
    adj, inst = g.structure["adjacency"], g.instance
    assert adj.shape == (64, 64) and (adj == adj.T).all() and adj.any(axis=1).all()
    # Only grid links: right, down or a diagonal of the 8 x 8 grid.
    r, c = np.divmod(np.arange(64), 8)
    ii, jj = np.nonzero(adj)
    assert (np.maximum(abs(r[ii] - r[jj]), abs(c[ii] - c[jj])) == 1).all()
    for j in range(inst.n_bids):
        b = inst.bundle(j)
        assert connected_components(csr_matrix(adj[np.ix_(b, b)]), directed=False)[0] == 1, j
    for members in groups(inst):  # substitutes grow to the first bundle's size
        assert len({inst.bundle(j).size for j in members}) == 1


def test_regions_with_jumps_has_disconnected_bundles_and_caps_bundle_size():
    g = regions(64, 400, np.random.default_rng(9), jump_prob=0.5)
    adj, inst = g.structure["adjacency"], g.instance
    disconnected = sum(
        connected_components(csr_matrix(adj[np.ix_(b, b)]), directed=False)[0] > 1
        for b in map(inst.bundle, range(inst.n_bids))
    )
    assert disconnected > 0
    assert regions(64, 200, np.random.default_rng(1), max_bundle=3).instance.bundle_sizes.max() <= 3


def test_arbitrary_relates_every_pair_and_prices_substitutes_within_budget():
    g = arbitrary(30, 200, np.random.default_rng(2))
    w, inst = g.structure["weight"], g.instance
    off = ~np.eye(30, dtype=bool)
    assert (w[off] > 0).all() and (w[off] <= 1).all() and (w == w.T).all()
    for members in groups(inst):
        first = members[0]
        sizes = {inst.bundle(j).size for j in members}
        assert len(sizes) == 1
        # Substitutes are priced at most budget_factor (1.5) times the first bid, and listed best first.
        assert (inst.values[members[1:]] <= 1.5 * inst.values[first] + 1e-9).all()
        assert (np.diff(inst.values[members[1:]]) <= 1e-9).all()
        assert len({tuple(sorted(inst.bundle(j).tolist())) for j in members}) == members.size


def test_paths_bids_are_simple_paths_in_the_network():
    g = paths(60, 300, np.random.default_rng(3))
    inst, edges, xy = g.instance, g.structure["edges"], g.structure["cities"]
    assert edges.shape == (inst.n_tasks, 2) and len({tuple(e) for e in edges.tolist()}) == inst.n_tasks
    ends_of = []
    for j in range(inst.n_bids):
        e = edges[inst.bundle(j)]
        cities, degree = np.unique(e, return_counts=True)
        # A simple path: connected, two ends of degree 1, every other city of degree 2.
        assert sorted(degree.tolist()) == [1, 1] + [2] * (cities.size - 2), j
        sub = csr_matrix(
            (np.ones(len(e)), (np.searchsorted(cities, e[:, 0]), np.searchsorted(cities, e[:, 1]))),
            shape=(cities.size, cities.size),
        )
        assert connected_components(sub, directed=False)[0] == 1
        ends = tuple(cities[degree == 1].tolist())
        ends_of.append(ends)
        # Value = d * distance - length with d <= 1.5, so below half the straight distance... and > 0.
        length = np.hypot(*(xy[e[:, 0]] - xy[e[:, 1]]).T).sum()
        straight = np.hypot(*(xy[ends[0]] - xy[ends[1]]))
        assert 0 < inst.values[j] <= 1.5 * straight - length + 1e-9
    for members in groups(inst):  # one bidder ships between one pair of cities
        assert len({ends_of[j] for j in members}) == 1


def test_scheduling_bids_are_contiguous_runs_before_a_deadline():
    inst = scheduling(50, 400, np.random.default_rng(4)).instance
    for j in range(inst.n_bids):
        b = np.sort(inst.bundle(j))
        assert (np.diff(b) == 1).all() and b.size <= 10
    for members in groups(inst):
        assert len({inst.bundle(j).size for j in members}) == 1  # one job length per bidder
        ends = np.array([inst.bundle(j).max() for j in members])
        assert (np.diff(ends) > 0).all()  # each run bid once, in order of its end
        assert (np.diff(inst.values[members]) <= 1e-12).all()  # later deadlines are worth less


def test_scheduling_known_values_for_a_single_slot_machine_of_two():
    # Two slots, jobs of length 1: a first deadline at slot 0 gives runs {0} (value dev) and, with a later
    # deadline, {1} at dev * 1 / 2; a first deadline at slot 1 gives runs {0}, {1} both at dev.
    inst = scheduling(2, 200, np.random.default_rng(0), max_length=1, additivity=0.0).instance
    for members in groups(inst):
        v = inst.values[members]
        assert np.isclose(v[1], v[0] / 2) or np.isclose(v[1], v[0])


def test_matching_bids_name_one_slot_per_airport():
    g = matching(40, 400, np.random.default_rng(6))
    inst, slots = g.instance, int(g.structure["slots"])
    assert slots == 10
    for j in range(inst.n_bids):
        takeoff, land = inst.bundle(j).tolist()
        (t1, a), (t2, b) = divmod(takeoff, 4), divmod(land, 4)
        assert a != b and (a, b) not in NO_FLIGHT and 0 <= t1 <= t2 < slots
    for members in groups(inst):
        assert len({tuple(np.array(inst.bundle(j)) % 4) for j in members}) == 1
        assert inst.values[members].max() == pytest.approx(inst.values[members[0]])  # on time is worth most
    assert AIRPORTS.shape == (4, 2)
    with pytest.raises(InstanceError, match="multiple of the 4 airports"):
        matching(42, 10, np.random.default_rng(0))


@pytest.mark.parametrize(
    "spec, expected", [("regions:100x1000", ("regions", 100, 1000)), ("paths:20x100", ("paths", 20, 100))]
)
def test_parse_spec(spec, expected):
    assert parse_spec(spec) == expected


@pytest.mark.parametrize(
    "spec, needle",
    [
        ("regions:100", "expected DIST:GOODSxBIDS"),
        ("lines:10x10", "unknown distribution 'lines'"),
        ("regions:0x10", "must be >= 1"),
    ],
)
def test_parse_spec_errors(spec, needle):
    with pytest.raises(ValueError, match=needle):
        parse_spec(spec)
