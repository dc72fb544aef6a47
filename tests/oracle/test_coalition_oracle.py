"""The exact oracle with coalition bids: a capacity row per agent over every bid naming it, in HiGHS's model,
the cvxpy model, the kept LP and the branch and bound; all of them against each other and against the
enumeration of every subset of bids."""

import numpy as np
import pytest
from hypothesis import given, settings
from wdp_strategies import instances, random_instances, subset_optimum

from fatigue_auction.allocators import ALLOCATORS, Bid, WDPInstance, local_search
from fatigue_auction.oracle import OPTIMAL, HighsOracle, cvxpy_solve, lp_bound
from fatigue_auction.oracle.branch_bound import EnumerationLimits, branch_and_bound
from fatigue_auction.oracle.model import ip_arrays

H0, H1, R = 0, 1, 2


@pytest.fixture(scope="module")
def fast():
    return HighsOracle()


def hand_solved() -> WDPInstance:
    # As in tests/allocators/test_coalitions.py: the joint bid (H0 + R, 6 s of each) excludes the robot's
    # bundle and its task 3 through R's capacity, and H0's task 3 through H0's.
    return WDPInstance.from_bids(
        4,
        [
            Bid(H0, [0], 6.0, 6.0, partners=(R,)),
            Bid(R, [1, 2], 11.6, 6.0),
            Bid(R, [3], 2.5, 5.0),
            Bid(H1, [1], 2.0, 5.0),
            Bid(H1, [2], 1.5, 5.0),
            Bid(H0, [0], 1.0, 4.0),
            Bid(H0, [3], 0.8, 5.0),
        ],
        capacities=[10.0, 10.0, 10.0],
    )


def test_model_has_a_capacity_row_per_agent_over_the_bids_naming_it():
    inst = hand_solved()
    arrays = ip_arrays(inst)
    # Tasks 0..3 are each in two bids (four task rows); H0 (demand 6+4+5 = 15), H1 (10: fits, no row) and R
    # (6+6+5 = 17): rows for H0 and R.
    assert arrays.capacity_agents.tolist() == [H0, R] and arrays.capacity_row0 == 4
    dense = np.zeros((arrays.n_rows, inst.n_bids))
    for j in range(inst.n_bids):
        for p in range(arrays.start[j], arrays.start[j + 1]):
            dense[arrays.index[p], j] = arrays.value[p]
    assert dense[4].tolist() == [6.0, 0.0, 0.0, 0.0, 0.0, 4.0, 5.0]  # H0: the joint bid and H0's own
    assert dense[5].tolist() == [6.0, 6.0, 5.0, 0.0, 0.0, 0.0, 0.0]  # R: the joint bid and R's own
    assert arrays.row_upper[4:].tolist() == [10.0, 10.0]
    every = ip_arrays(inst, all_capacity_rows=True)
    assert every.capacity_agents.tolist() == [H0, H1, R]


def test_hand_solved_optimum_on_every_path(fast):
    inst = hand_solved()
    assert subset_optimum(inst) == pytest.approx(13.4)
    for r in (fast.solve(inst), cvxpy_solve(inst), HighsOracle(options={}, warm_start=False).solve(inst)):
        assert r.status == OPTIMAL and r.winners.tolist() == [1, 5, 6] and r.objective == pytest.approx(13.4)
    assert branch_and_bound(inst, np.array([0, 3, 4])).winners.tolist() == [1, 5, 6]
    # From the paper greedy's 9.5 the LP does not certify, so check() searches (the Lagrangian search, or on the
    # earlier route the branch and bound).
    result, lp = fast.check(inst, ALLOCATORS["paper"](inst).winners)
    assert result.certificate in ("lagrangian", "search") and result.winners.tolist() == [1, 5, 6]
    assert lp >= 13.4 - 1e-9
    result = HighsOracle(search=None).check(inst, ALLOCATORS["paper"](inst).winners)[0]
    assert result.certificate == "enumeration" and result.winners.tolist() == [1, 5, 6]
    off = HighsOracle(search=None, enumeration=EnumerationLimits(max_bids=0)).check(inst, np.array([0, 3, 4]))[0]
    assert off.certificate == "mip" and off.objective == pytest.approx(13.4)


def test_joint_bid_that_only_fits_alone():
    # Operator 0 and robot 1 together (4 s of each) against each one's own task: the operator has 5 s, the
    # robot 6 s. Joint + robot's (4 + 3 = 7 > 6) does not fit; joint + operator's (4 + 2 = 6 > 5) neither.
    inst = WDPInstance.from_bids(
        3, [Bid(0, [0], 5.0, 4.0, partners=(1,)), Bid(1, [1], 2.0, 3.0), Bid(0, [2], 2.0, 2.0)], capacities=[5.0, 6.0]
    )
    assert subset_optimum(inst) == 5.0
    for r in (HighsOracle().solve(inst), cvxpy_solve(inst)):
        assert r.winners.tolist() == [0]
    assert lp_bound(inst) >= 5.0


def test_highs_equals_cvxpy_on_300_random_coalition_instances(fast):
    for inst in random_instances(300, seed=22, coalitions=0.3, n_agents=3):
        a, b = fast.solve(inst), cvxpy_solve(inst)
        assert a.status == b.status == OPTIMAL
        assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)
        assert inst.violations(a.winners) == [] and inst.violations(b.winners) == []


@settings(max_examples=150, deadline=None)
@given(instances(max_tasks=6, max_bids=12, min_bids=1, coalitions=0.4))
def test_highs_cvxpy_and_branch_and_bound_equal_the_subset_enumeration(inst):
    best = subset_optimum(inst)
    for r in (HighsOracle().solve(inst), cvxpy_solve(inst)):
        assert r.status == OPTIMAL and r.objective == pytest.approx(best, rel=1e-9, abs=1e-9)
        assert inst.violations(r.winners) == []
    s = branch_and_bound(inst, ALLOCATORS["paper"](inst).winners)
    assert s.complete and inst.welfare(s.winners) == pytest.approx(best, rel=1e-9, abs=1e-9)
    assert lp_bound(inst) >= best - 1e-7


@pytest.mark.parametrize("route", ["search", "enumeration"])
def test_check_on_coalition_instances_returns_the_optimum(fast, route):
    oracle = fast if route == "search" else HighsOracle(search=None)
    seen = set()
    for inst in random_instances(200, seed=23, n_bids=(1, 36), coalitions=0.4, n_agents=3):
        expected = fast.solve(inst).objective
        for name in ("paper", "local_search"):
            incumbent = ALLOCATORS[name](inst).winners
            result, lp = oracle.check(inst, incumbent)
            seen.add(result.certificate)
            assert result.status == OPTIMAL and inst.violations(result.winners) == []
            assert result.objective == pytest.approx(expected, rel=1e-9, abs=1e-9)
            assert lp >= result.objective - 1e-7
    if route == "search":
        assert {"lp", "search"} <= seen <= {"lp", "all bids", "lagrangian", "search"}
    else:
        assert {"lp", "enumeration", "mip"} <= seen


def test_branch_and_bound_equals_highs_on_seeded_coalition_instances():
    mip = HighsOracle(warm_start=False)
    for inst in random_instances(300, seed=24, n_tasks=(2, 14), n_bids=(1, 25), coalitions=0.3, n_agents=4):
        r = branch_and_bound(inst, local_search(inst).winners)
        assert r.complete
        assert inst.welfare(r.winners) == pytest.approx(mip.solve(inst).objective, rel=1e-9, abs=1e-9)


def test_kept_lp_model_follows_coalition_structures():
    """The kept LP sees the agent sets as structure: the same bundles with and without a coalition are two
    models, and updating durations of a coalition bid changes its coefficient in every agent's row."""
    from fatigue_auction.oracle.highs import LP_OPTIONS, ReusedLP, configured_highs, highs_lp

    def fresh(inst):
        h = configured_highs(LP_OPTIONS)
        h.passModel(highs_lp(inst, ip_arrays(inst), integer=False))
        h.run()
        return h.getInfo().objective_function_value

    rng = np.random.default_rng(9)
    lp = ReusedLP()
    shapes = [((0, [0, 1]), ()), ((1, [1]), (0,)), ((2, [2]), ()), ((0, [2, 3]), (2,)), ((2, [0, 3]), (1, 0))]
    for _trial in range(40):
        caps = [float(rng.choice([np.inf, rng.uniform(1.0, 5.0)])) for _ in range(3)]
        bids = [Bid(a, t, float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 2.5)), -1, p) for (a, t), p in shapes]
        inst = WDPInstance.from_bids(4, bids, capacities=caps)
        assert lp.value(inst) == pytest.approx(fresh(inst), rel=1e-12, abs=1e-12)
    assert lp.models_passed == 1
    plain = WDPInstance.from_bids(4, [b._replace(partners=()) for b in bids], capacities=caps)
    assert lp.value(plain) == pytest.approx(fresh(plain), rel=1e-12, abs=1e-12) and lp.models_passed == 2
