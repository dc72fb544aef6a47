"""Greedy allocators and local search: worst-case witnesses, hand-solved instances, the literal Algorithm 1
as reference, and feasibility on thousands of random instances."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from wdp_strategies import brute_force_optimum, instances, random_instances

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, local_search, los, lp_greedy, paper
from fatigue_auction.allocators.generators import cell_instance, random_instance
from fatigue_auction.allocators.greedy import BACKENDS, los_scores, order_by, paper_scores
from fatigue_auction.allocators.lp_greedy import LP_EPS, exact_lp_relaxation, lp_relaxation
from fatigue_auction.allocators.reference import literal_greedy

INF = math.inf


def test_registry_names():
    assert list(ALLOCATORS) == ["paper", "los", "local_search", "lp_greedy"]


# ---------------------------------------------------------------------------- worst-case witnesses
def test_witness_half_paper_greedy_takes_the_human_bid():
    inst = WDPInstance.from_bids(2, [(0, [0], 1.01), (1, [0, 1], 2.00)])
    a = paper(inst)
    assert a.winners.tolist() == [0] and a.welfare == pytest.approx(1.01)
    assert a.welfare / 2.00 == pytest.approx(0.505)
    assert los(inst).welfare == 2.00 and local_search(inst).welfare == 2.00


def test_witness_one_over_k():
    inst = WDPInstance.from_bids(5, [(0, [0], 1.01), (1, [0, 1, 2, 3, 4], 5.00)])
    assert paper(inst).welfare / 5.00 == pytest.approx(0.202)  # = 1.01/k with k = 5
    assert brute_force_optimum(inst) == 5.00


def test_witness_los_takes_the_bundle():
    inst = WDPInstance.from_bids(5, [(0, [0, 1, 2, 3, 4], 2.26)] + [(1, [t], 1.0) for t in range(5)])
    assert los(inst).winners.tolist() == [0]
    assert los(inst).welfare / 5.0 == pytest.approx(0.452)
    assert paper(inst).welfare == 5.0 and local_search(inst).welfare == 5.0


# ---------------------------------------------------------------------------- known answers
def test_additive_bids_with_all_singletons_are_solved_optimally_by_paper_and_local_search():
    rng = np.random.default_rng(3)
    per_task = rng.uniform(0.1, 3.0, size=(3, 12))  # 3 agents, 12 tasks
    bids = [(a, [t], float(per_task[a, t])) for a in range(3) for t in range(12)]
    # Additive bundle bids: each is worth exactly the sum of its agent's singletons.
    for _ in range(40):
        a = int(rng.integers(3))
        s = rng.choice(12, size=int(rng.integers(2, 5)), replace=False).tolist()
        bids.append((a, s, float(per_task[a, s].sum())))
    inst = WDPInstance.from_bids(12, bids)
    optimum = per_task.max(axis=0).sum()  # each task to its highest bidder
    # b/|S| of an additive bundle is the mean of its singletons, never above the best of them: the greedy
    # always takes a highest-value singleton first (local search starts from it, so it is optimal too).
    for allocate in (paper, local_search):
        assert allocate(inst).welfare == pytest.approx(optimum)


def test_los_is_not_optimal_on_additive_bids():
    # The issue expected every allocator to be optimal here; b/sqrt(|S|) is not: sqrt(|S|) * mean favours
    # the additive bundle {A, B} = 1.0 + 1.0 (score 1.414) over the other agent's better A = 1.2.
    inst = WDPInstance.from_bids(2, [(0, [0], 1.0), (0, [1], 1.0), (0, [0, 1], 2.0), (1, [0], 1.2)])
    assert paper(inst).welfare == pytest.approx(2.2) == brute_force_optimum(inst)
    assert los(inst).winners.tolist() == [2] and los(inst).welfare == 2.0


def test_capacity_hand_solved():
    # Robot (agent 1) has 10 s: {0,1} (8 s, 5.0) and {2} (4 s, 2.2) cannot both fit; {2} + {3} (6 s) can.
    inst = WDPInstance.from_bids(
        4,
        [
            (1, [0, 1], 5.0, 8.0),
            (1, [2], 2.2, 4.0),
            (1, [3], 2.9, 6.0),
            (0, [0], 1.0, 9.0),
            (0, [1], 0.9, 9.0),
        ],
        capacities=[10.0, 10.0],
    )
    # b/|S| order: bid 2 (2.9), 0 (2.5), 1 (2.2), 3, 4. Takes 2 (6 s); 0 (8 s) no longer fits; takes 1 (10 s);
    # human: bid 3 (9 s), then bid 4 does not fit. Welfare 2.9 + 2.2 + 1.0 = 6.1.
    a = paper(inst)
    assert a.winners.tolist() == [1, 2, 3] and a.welfare == pytest.approx(6.1)
    # Alternatives: robot {0,1} alone (its 8 s leave no room for {2} or {3}, the human's t0/t1 are taken): 5.0.
    assert brute_force_optimum(inst) == pytest.approx(6.1)
    assert local_search(inst).welfare == pytest.approx(6.1)


def test_local_search_evicts_by_capacity():
    # Greedy fills the robot's 10 s with two cheap 5 s bids; the best move swaps both for one 10 s bid.
    # The 5-task bid scores below 3.0 both per task (1.3) and per sqrt(task) (2.91), so both greedies miss it.
    inst = WDPInstance.from_bids(
        7,
        [
            (0, [0], 3.0, 5.0),
            (0, [1], 3.0, 5.0),
            (0, [2, 3, 4, 5, 6], 6.5, 10.0),
        ],
        capacities=[10.0],
    )
    assert paper(inst).welfare == 6.0 and los(inst).welfare == 6.0
    a = local_search(inst)
    assert a.winners.tolist() == [2] and a.welfare == 6.5


def test_xor_hand_solved():
    # One bidder's three substitutable bids (group 4) against a second bidder's singletons.
    inst = WDPInstance.from_bids(
        3,
        [
            (0, [0], 3.0, 0.0, 4),
            (0, [1], 2.8, 0.0, 4),
            (0, [0, 1, 2], 6.0, 0.0, 4),
            (1, [1], 1.0),
            (1, [2], 1.5),
        ],
    )
    # b/|S|: bid 0 (3.0) wins, group closes; bid 2 and bid 1 blocked; then 4 (1.5), 3 (1.0): 5.5.
    assert paper(inst).winners.tolist() == [0, 3, 4] and paper(inst).welfare == 5.5
    assert brute_force_optimum(inst) == 6.0
    assert local_search(inst).welfare == 6.0


def test_a_bid_longer_than_its_agents_capacity_never_wins():
    inst = WDPInstance.from_bids(1, [(0, [0], 9.0, 5.0), (1, [0], 1.0, 1.0)], capacities=[4.0, INF])
    for allocate in ALLOCATORS.values():
        assert allocate(inst).winners.tolist() == [1]


def test_ties_go_to_the_lower_bid_index():
    inst = WDPInstance.from_bids(2, [(0, [0, 1], 2.0), (1, [0], 1.0), (1, [1], 1.0)])
    assert paper(inst).winners.tolist() == [0]
    inst = WDPInstance.from_bids(2, [(1, [0], 1.0), (0, [0, 1], 2.0), (1, [1], 1.0)])
    assert paper(inst).winners.tolist() == [0, 2]


# ---------------------------------------------------------------------------- sort-once = literal Algorithm 1
@settings(max_examples=400, deadline=None)
@given(instances())
def test_sort_once_scan_equals_literal_rescanning_loop(inst):
    assert paper(inst).winners.tolist() == literal_greedy(inst).tolist()
    assert los(inst).winners.tolist() == literal_greedy(inst, lambda v, s: v / math.sqrt(s)).tolist()


@pytest.mark.parametrize("seed", range(3))
def test_sort_once_equals_literal_on_larger_random_instances(seed):
    rng = np.random.default_rng(seed)
    inst = cell_instance(10, 60, rng, horizon=30.0, xor=True)
    assert paper(inst).winners.tolist() == literal_greedy(inst).tolist()
    inst = random_instance(30, 150, rng)
    assert paper(inst).winners.tolist() == literal_greedy(inst).tolist()


@pytest.mark.skipif(len(BACKENDS) < 2, reason="numba not installed")
@pytest.mark.parametrize("seed", range(4))
def test_compiled_and_pure_numpy_paths_agree(seed):
    rng = np.random.default_rng(100 + seed)
    for inst in (random_instance(200, 3000, rng, weighted=True), cell_instance(9, 50, rng, xor=True)):
        for scores in (paper_scores(inst), los_scores(inst)):
            assert np.array_equal(order_by(scores, "numba"), order_by(scores, "python"))
        for allocate in (paper, los, local_search, lp_greedy):
            a, b = allocate(inst, backend="numba"), allocate(inst, backend="python")
            assert a.winners.tolist() == b.winners.tolist() and a.welfare == b.welfare


def test_radix_order_breaks_ties_by_index_like_a_stable_sort():
    scores = np.array([1.0, 3.0, 1.0, 3.0, 2.0, 1.0] * 400)  # > RADIX_MIN_BIDS, many ties
    expected = np.argsort(-scores, kind="stable")
    for backend in BACKENDS:
        assert np.array_equal(order_by(scores, backend), expected)


# ---------------------------------------------------------------------------- feasibility and local search
def check_feasible(inst):
    results = {name: allocate(inst) for name, allocate in ALLOCATORS.items()}
    for name, a in results.items():
        assert inst.violations(a.winners) == [], name
        assert a.welfare == pytest.approx(inst.welfare(a.winners))
        assert np.all(np.diff(a.winners) > 0)
    assert results["local_search"].welfare >= max(results["paper"].welfare, results["los"].welfare) - 1e-9


@pytest.mark.slow
@settings(max_examples=500, deadline=None)
@given(instances(max_tasks=10, max_bids=30))
def test_every_allocator_returns_a_feasible_allocation(inst):
    check_feasible(inst)


def test_every_allocator_is_feasible_on_3000_seeded_instances():
    # Cheaper to draw than hypothesis examples, so many more of them: capacities and xor groups throughout.
    for inst in random_instances(3000, seed=11):
        check_feasible(inst)


@settings(max_examples=150, deadline=None)
@given(instances(max_tasks=6, max_bids=9))
def test_no_allocator_beats_the_brute_force_optimum(inst):
    best = brute_force_optimum(inst)
    for allocate in ALLOCATORS.values():
        assert allocate(inst).welfare <= best + 1e-9


@settings(max_examples=200, deadline=None)
@given(instances(max_tasks=8, max_bids=16, capacities=False))
def test_local_search_ends_where_no_single_insertion_gains(inst):
    # Without capacities an insertion evicts exactly the winners sharing a task or the xor group.
    a = local_search(inst)
    won = set(a.winners.tolist())
    for j in set(range(inst.n_bids)) - won:
        conflicts = {
            w
            for w in won
            if set(inst.bundle(w).tolist()) & set(inst.bundle(j).tolist())
            or (inst.xor_group[j] >= 0 and inst.xor_group[w] == inst.xor_group[j])
        }
        assert inst.values[j] <= sum(inst.values[w] for w in conflicts) + 1e-9


def test_local_search_respects_a_zero_time_budget():
    inst = WDPInstance.from_bids(2, [(0, [0], 1.01), (1, [0, 1], 2.00)])
    # No sweep runs: the better greedy comes back unchanged.
    assert local_search(inst, time_budget=0.0).welfare == 2.00
    rng = np.random.default_rng(5)
    big = random_instance(300, 3000, rng)
    start = max(paper(big).welfare, los(big).welfare)
    assert local_search(big, time_budget=0.0).welfare == start
    assert local_search(big).welfare >= start


# ---------------------------------------------------------------------------- one-call compiled paths
@pytest.mark.skipif(len(BACKENDS) < 2, reason="numba not installed")
@settings(max_examples=400, deadline=None)
@given(instances(max_tasks=8, max_bids=20))
def test_one_call_allocators_equal_the_step_by_step_path(inst):
    # The compiled paper/los/local search against the numpy set-up around the scan and sweep kernels (the
    # python backend, and local search with a time budget that never runs out): same winners, same welfare.
    for allocate in (paper, los, local_search, lp_greedy):
        a, b = allocate(inst, backend="numba"), allocate(inst, backend="python")
        assert a.winners.tolist() == b.winners.tolist() and a.welfare == b.welfare
    a, b = local_search(inst), local_search(inst, time_budget=1e9)
    assert a.winners.tolist() == b.winners.tolist() and a.welfare == b.welfare


def test_equal_welfare_starts_keep_the_paper_greedys():
    # paper takes {0} and {1} (1.0 + 1.0), los the bundle {0,1} (2.0): a tie, so local search starts from
    # (and, as nothing gains, returns) paper's allocation, on both paths.
    inst = WDPInstance.from_bids(2, [(0, [0], 1.0), (1, [1], 1.0), (1, [0, 1], 2.0)])
    assert paper(inst).winners.tolist() == [0, 1] and los(inst).winners.tolist() == [2]
    assert local_search(inst).winners.tolist() == [0, 1] == local_search(inst, time_budget=1e9).winners.tolist()


def test_compiled_sum_is_numpys_bit_for_bit():
    from fatigue_auction.allocators._kernels import numpy_sum

    rng = np.random.default_rng(9)
    for n in [*range(300), 1023, 1024, 1025, 4099, 20000]:
        a = rng.uniform(0, 1, n) * 10.0 ** rng.integers(-3, 17, n)  # wide magnitudes: order matters
        assert numpy_sum(a) == a.sum()


@settings(max_examples=300, deadline=None)
@given(instances(max_tasks=6, max_bids=10), st.lists(st.integers(-1, 11), max_size=6))
def test_is_feasible_agrees_with_violations(inst, winners):
    w = np.array(winners, dtype=np.int64)
    if w.size and (w.min() < 0 or w.max() >= inst.n_bids):
        assert not inst.is_feasible(w)
        return
    assert inst.is_feasible(w) == (inst.violations(w) == [])
    for name, allocate in ALLOCATORS.items():
        assert inst.is_feasible(allocate(inst).winners), name


# ---------------------------------------------------------------------------- LP-guided greedy
def test_lp_greedy_solves_the_witnesses():
    # LP optima here are integral (the optimal bids at 1), so the LP order takes exactly them.
    for bids, n, optimum in (
        ([(0, [0], 1.01), (1, [0, 1], 2.00)], 2, 2.0),
        ([(0, [0], 1.01), (1, [0, 1, 2, 3, 4], 5.00)], 5, 5.0),
        ([(0, [0, 1, 2, 3, 4], 2.26)] + [(1, [t], 1.0) for t in range(5)], 5, 5.0),
    ):
        assert lp_greedy(WDPInstance.from_bids(n, bids)).welfare == pytest.approx(optimum)


def test_lp_greedy_on_a_fractional_lp_orders_by_lp_value():
    # A triangle of pairwise-overlapping bids {0,1}, {1,2}, {0,2} at 1.0 each: the LP puts 1/2 on each
    # (value 1.5); any one bid is optimal (1.0). Adding the singleton {3} at 0.1 (x = 1) it comes first.
    inst = WDPInstance.from_bids(4, [(0, [0, 1], 1.0), (0, [1, 2], 1.0), (0, [0, 2], 1.0), (0, [3], 0.1)])
    x = exact_lp_relaxation(inst)
    assert inst.values @ x == pytest.approx(1.6) and x == pytest.approx([0.5, 0.5, 0.5, 1.0])
    sol = lp_relaxation(inst)
    assert sol.lower >= (1 - LP_EPS) * 1.6 and sol.upper >= 1.6 - 1e-9
    a = lp_greedy(inst)
    assert 3 in a.winners.tolist() and len(a.winners) == 2 and a.welfare == pytest.approx(1.1)


@settings(max_examples=60, deadline=None)
@given(instances(max_tasks=8, max_bids=16))
def test_approximate_lp_is_feasible_and_within_its_eps_of_the_exact_lp(inst):
    from fatigue_auction.oracle import lp_bound

    if inst.n_bids == 0:
        return
    exact = lp_bound(inst)  # the oracle's own HiGHS model
    assert inst.values @ exact_lp_relaxation(inst) == pytest.approx(exact, rel=1e-7, abs=1e-7)
    sol = lp_relaxation(inst)
    tol = 1e-7 * max(1.0, exact)
    assert np.all(sol.x >= 0) and np.all(sol.x <= 1 + 1e-12)
    # Feasible: every task, group and capacity row at most full.
    owner = np.repeat(np.arange(inst.n_bids), inst.bundle_sizes)
    assert np.all(np.bincount(inst.bid_tasks, sol.x[owner], inst.n_tasks) <= 1 + 1e-9)
    grouped = inst.xor_group >= 0
    assert np.all(np.bincount(inst.xor_group[grouped], sol.x[grouped], inst.n_groups) <= 1 + 1e-9)
    used = np.bincount(inst.bid_agent, inst.durations * sol.x, inst.n_agents)
    assert np.all(used <= inst.capacities * (1 + 1e-9) + 1e-12)
    # The certificate brackets the exact LP, and the value is within the stated (1 - eps).
    assert sol.lower == pytest.approx(inst.values @ sol.x, rel=1e-9, abs=1e-12)
    assert sol.lower <= exact + tol and sol.upper >= exact - tol
    assert sol.lower >= (1 - LP_EPS) * exact - tol


@settings(max_examples=60, deadline=None)
@given(instances(max_tasks=8, max_bids=16))
def test_lp_greedy_keeps_every_bid_the_lp_sets_above_one_half(inst):
    x = lp_relaxation(inst).x
    # Feasible x: two bids sharing a task or an xor group cannot both exceed 1/2, so these come first and win
    # unless a capacity stops them; local search never loses welfare.
    top = np.flatnonzero(x > 0.5 + 1e-9)
    if np.isfinite(inst.capacities).any():
        return
    assert lp_greedy(inst).welfare >= inst.values[top].sum() - 1e-9


@pytest.mark.parametrize("kind", ["random", "regions", "paths", "scheduling", "matching"])
def test_approximate_lp_on_cats_instances_stays_within_eps(kind):
    from fatigue_auction.allocators.distributions import DISTRIBUTIONS

    rng = np.random.default_rng(5)
    inst = random_instance(60, 400, rng) if kind == "random" else DISTRIBUTIONS[kind](40, 400, rng).instance
    exact = float(inst.values @ exact_lp_relaxation(inst))
    sol = lp_relaxation(inst)
    assert (1 - LP_EPS) * exact - 1e-9 <= sol.lower <= exact + 1e-9 <= sol.upper + 2e-9
    a = lp_greedy(inst)
    assert inst.is_feasible(a.winners) and a.winners.tolist() == lp_greedy(inst).winners.tolist()
