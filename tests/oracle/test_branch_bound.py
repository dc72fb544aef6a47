"""The compiled branch and bound against HiGHS's MIP and brute force; how check() uses it on the route without
the Lagrangian search (``search=None``), and what it does when an instance is too large or the two solvers
disagree."""

import numpy as np
import pytest
from hypothesis import given, settings
from wdp_strategies import brute_force_optimum, instances, random_instances

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, local_search
from fatigue_auction.oracle import OPTIMAL, HighsOracle, OracleError
from fatigue_auction.oracle.branch_bound import EnumerationLimits, branch_and_bound


@pytest.fixture(scope="module")
def mip():
    return HighsOracle(warm_start=False)


def test_hand_solved_capacity_and_xor():
    # Robot 10 s: {0,1} (8 s) excludes {2} (4 s) and {3} (6 s); best is {2},{3} plus the human's {0}.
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
    r = branch_and_bound(inst, np.array([0]))
    assert r.complete and r.winners.tolist() == [1, 2, 3]
    xor = WDPInstance.from_bids(
        3,
        [
            (0, [0], 3.0, 0.0, 4),
            (0, [1], 2.8, 0.0, 4),
            (0, [0, 1, 2], 6.0, 0.0, 4),
            (1, [1], 1.0),
            (1, [2], 1.5),
        ],
    )
    assert branch_and_bound(xor, np.array([0, 4])).winners.tolist() == [2]


def test_triangle_goes_to_enumeration_with_the_lp_above_the_optimum():
    # Three pairwise-overlapping pairs: the LP takes each at 1/2 (3.0), the optimum is one pair (2.0). Bid 1
    # is worth a little more, so the optimum is unique.
    inst = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.5), (0, [0, 2], 2.0)])
    result, lp = HighsOracle(search=None).check(inst, np.array([0]))
    assert (result.certificate, result.status, result.winners.tolist(), result.objective) == (
        "enumeration",
        OPTIMAL,
        [1],
        2.5,
    )
    assert lp == pytest.approx(3.25) and result.dual_bound == 2.5


def test_capacity_slack_is_the_one_of_violations():
    # Two bids of one agent with capacity 10 s: their durations sum to 10 s plus 5e-9 (inside the relative
    # slack CAPACITY_TOL = 1e-9 of 10 s: both win) or plus 2e-8 (outside: only the better one wins).
    for extra, expected in ((5e-9, [0, 1]), (2e-8, [1])):
        inst = WDPInstance.from_bids(2, [(0, [0], 1.0, 5.0), (0, [1], 1.5, 5.0 + extra)], capacities=[10.0])
        r = branch_and_bound(inst, np.array([1]))
        assert r.winners.tolist() == expected
        assert (inst.violations(np.array([0, 1])) == []) == (expected == [0, 1]) == inst.is_feasible([0, 1])


@settings(max_examples=300, deadline=None)
@given(instances(max_tasks=8, max_bids=16, min_bids=1))  # no bids: test_equals_brute_force
def test_equals_highs_mip_with_capacities_and_xor_groups(inst):
    start = ALLOCATORS["paper"](inst).winners
    r = branch_and_bound(inst, start)
    assert r.complete and inst.violations(r.winners) == []
    assert inst.welfare(r.winners) >= inst.welfare(start)
    expected = HighsOracle(warm_start=False).solve(inst)
    assert expected.status == OPTIMAL
    assert inst.welfare(r.winners) == pytest.approx(expected.objective, rel=1e-9, abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(instances(max_tasks=6, max_bids=9))
def test_equals_brute_force(inst):
    r = branch_and_bound(inst, np.zeros(0, np.int64))
    assert r.complete and inst.welfare(r.winners) == pytest.approx(brute_force_optimum(inst), rel=1e-12)


def test_equals_highs_mip_on_seeded_instances_up_to_the_size_limit(mip):
    for inst in random_instances(400, seed=71, n_tasks=(2, 14), n_bids=(1, EnumerationLimits.max_bids + 1)):
        r = branch_and_bound(inst, local_search(inst).winners)
        assert r.complete
        assert inst.welfare(r.winners) == pytest.approx(mip.solve(inst).objective, rel=1e-9, abs=1e-9)


def uncertified(n_bids: tuple[int, int], seed: int) -> list[tuple[WDPInstance, np.ndarray]]:
    """Seeded instances whose best greedy the LP relaxation does not certify (so check() must search)."""
    oracle = HighsOracle(search=None)
    out = []
    for inst in random_instances(300, seed=seed, n_tasks=(6, 14), n_bids=n_bids):
        incumbent = local_search(inst).winners
        if oracle.lp_bound(inst) > inst.welfare(incumbent) + 1e-6:
            out.append((inst, incumbent))
    assert len(out) >= 5
    return out


def test_check_uses_enumeration_up_to_max_bids_and_highs_beyond():
    small = HighsOracle(search=None, enumeration=EnumerationLimits(max_bids=24))
    off = HighsOracle(search=None, enumeration=EnumerationLimits(max_bids=0))
    for inst, incumbent in uncertified((8, 40), seed=81):
        a, lp_a = small.check(inst, incumbent)
        b, lp_b = off.check(inst, incumbent)
        assert a.certificate == ("enumeration" if inst.n_bids <= 24 else "mip") and b.certificate == "mip"
        assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)
        assert lp_a == pytest.approx(lp_b, rel=1e-12) and a.dual_bound <= lp_a + 1e-9


def test_node_limit_hands_the_instance_to_highs():
    inst, incumbent = uncertified((15, 25), seed=91)[0]
    assert not branch_and_bound(inst, incumbent, max_nodes=1).complete
    result, _ = HighsOracle(search=None, enumeration=EnumerationLimits(max_nodes=1)).check(inst, incumbent)
    assert result.certificate == "mip"
    assert result.objective == pytest.approx(HighsOracle(search=None).check(inst, incumbent)[0].objective, rel=1e-12)


def test_an_lp_below_the_proven_optimum_is_an_error():
    inst = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.5), (0, [0, 2], 2.0)])
    oracle = HighsOracle(search=None)
    oracle.check(inst, np.array([0]))

    class Broken:
        def value(self, inst):
            return 2.4  # below the optimum 2.5, above the incumbent's 2.0: the LP does not certify

    oracle._lp = Broken()
    with pytest.raises(OracleError, match="below the optimum"):
        oracle.check(inst, np.array([0]))


def test_limits_are_validated():
    with pytest.raises(ValueError, match="max_nodes"):
        EnumerationLimits(max_nodes=0)


def test_an_infeasible_incumbent_is_rejected():
    inst = WDPInstance.from_bids(2, [(0, [0], 1.0), (1, [0, 1], 1.5)])
    with pytest.raises(ValueError, match="task 0 won 2 times"):
        branch_and_bound(inst, np.array([0, 1]))


def test_tied_optima_are_left_to_highs_unless_tie_tol_is_zero():
    # Three pairwise-overlapping pairs all worth 2.0: three optima of 2.0, LP 3.0. HiGHS decides which wins
    # (as before the branch and bound existed); with tie_tol = 0 the incumbent is kept.
    inst = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.0), (0, [0, 2], 2.0)])
    assert branch_and_bound(inst, np.array([2]), tie_tol=1e-6).tied
    assert not branch_and_bound(inst, np.array([2])).tied  # no tie search by default
    faithful, lp = HighsOracle(search=None).check(inst, np.array([2]))
    expected = HighsOracle(search=None, enumeration=EnumerationLimits(max_bids=0)).check(inst, np.array([2]))[0]
    assert (faithful.certificate, faithful.winners.tolist()) == ("mip", expected.winners.tolist())
    keep, _ = HighsOracle(search=None, enumeration=EnumerationLimits(tie_tol=0.0)).check(inst, np.array([2]))
    assert (keep.certificate, keep.winners.tolist(), keep.objective, lp) == ("enumeration", [2], 2.0, 3.0)
    # A bundle worth exactly the sum of its parts ties with them; a unique optimum is no tie.
    parts = WDPInstance.from_bids(2, [(1, [0], 1.0), (1, [1], 2.0), (1, [0, 1], 3.0), (0, [0, 1], 2.5)])
    assert branch_and_bound(parts, np.array([2]), tie_tol=1e-6).tied
    unique = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.5), (0, [0, 2], 2.0)])
    assert not branch_and_bound(unique, np.array([1]), tie_tol=1e-6).tied
