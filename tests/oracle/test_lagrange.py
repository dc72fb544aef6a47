"""The Lagrangian search (oracle.lagrange) against HiGHS's MIP, cvxpy and brute force: on logged shift rounds
(joint bids included), on random instances with capacities, xor groups and coalition bids, and on hand-made
tied instances for its tie rule."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from wdp_strategies import instances, random_instances, subset_optimum

from fatigue_auction.allocators import ALLOCATORS, Bid, WDPInstance
from fatigue_auction.oracle import OPTIMAL, HighsOracle, SearchLimits, cvxpy_solve, lagrangian_search
from fatigue_auction.oracle.branch_bound import EnumerationLimits
from fatigue_auction.oracle.highs import CERTIFY_TOL
from fatigue_auction.oracle.lagrange import DEFAULT_WORK
from fatigue_auction.oracle.lagrange import RULE_TIE_TOL as TIE_TOL

DATA = Path(__file__).parent / "data" / "shift_rounds.npz"
GREEDY = ("paper", "los", "local_search")  # the master's incumbent: the best of these


def logged_rounds() -> list[tuple[WDPInstance, float, float]]:
    """The 50 committed shift rounds (36 at nominal demand, 14 at 1.5x; every one with joint bids, three in four
    of them rounds that HiGHS's MIP had to solve): (instance, HiGHS's logged optimum, demand)."""
    d = np.load(DATA)
    out = []
    for k in range(d["n_tasks"].size):

        def part(name, k=k):
            off = d[name + "_offsets"]
            return d[name][off[k] : off[k + 1]].astype(
                np.float64 if name in ("bid_values", "bid_durations", "capacities") else int
            )

        lead, partner, caps = part("bid_agent"), part("bid_partner"), part("capacities")
        bids = [
            Bid(int(a), part("bid_tasks")[p0:p1].tolist(), float(v), float(t), -1, (int(q),) if q >= 0 else ())
            for a, q, v, t, p0, p1 in zip(
                lead,
                partner,
                part("bid_values"),
                part("bid_durations"),
                part("bid_ptr")[:-1],
                part("bid_ptr")[1:],
                strict=True,
            )
        ]
        out.append(
            (WDPInstance.from_bids(int(d["n_tasks"][k]), bids, capacities=caps), float(d["optimum"][k]), d["demand"][k])
        )
    return out


def incumbent_of(inst: WDPInstance) -> np.ndarray:
    return max((ALLOCATORS[g](inst) for g in GREEDY), key=lambda a: a.welfare).winners


@pytest.fixture(scope="module")
def rounds():
    return logged_rounds()


def test_logged_rounds_are_shift_rounds_with_joint_bids(rounds):
    assert len(rounds) == 50 and sum(demand == 1.5 for _, _, demand in rounds) == 14
    assert all(inst.has_coalitions and inst.n_agents == 5 for inst, _, _ in rounds)
    assert max(inst.n_bids for inst, _, _ in rounds) == 260


def test_logged_rounds_same_optimum_as_highs_and_cvxpy(rounds):
    mip = HighsOracle(warm_start=False)
    certificates = set()
    for inst, logged, _ in rounds:
        found = lagrangian_search(inst, incumbent_of(inst))
        assert found.complete and inst.is_feasible(found.winners)
        certificates.add(found.certificate)
        value = inst.welfare(found.winners)
        highs = mip.solve(inst)
        assert highs.status == OPTIMAL
        # HiGHS's optimum to within its tolerance, and the value logged by the run (HiGHS's, with the time limit
        # it never reached on these rounds).
        assert value == pytest.approx(highs.objective, rel=1e-9, abs=1e-9)
        assert value == pytest.approx(logged, rel=1e-9, abs=1e-9)
        assert found.bound >= value - 1e-9 * max(1.0, value)
    assert certificates == {"lagrangian", "search"}


def test_logged_rounds_against_cvxpy(rounds):
    for inst, _, _ in rounds[::5]:
        found = lagrangian_search(inst, incumbent_of(inst))
        assert inst.welfare(found.winners) == pytest.approx(cvxpy_solve(inst).objective, rel=1e-9, abs=1e-9)


def test_check_on_logged_rounds_with_and_without_the_lp(rounds):
    with_lp, without = HighsOracle(), HighsOracle(lp_bound=False)
    by_mip = []
    for inst, logged, _ in rounds:
        incumbent = incumbent_of(inst)
        a, lp = with_lp.check(inst, incumbent)
        b, none = without.check(inst, incumbent)
        assert np.isnan(none) and lp >= a.objective - 1e-7
        assert a.objective == inst.welfare(a.winners) and b.objective == inst.welfare(b.winners)
        assert a.objective == pytest.approx(logged, rel=1e-9, abs=1e-9)
        assert b.objective == a.objective or (b.certificate == "mip" and b.objective == pytest.approx(a.objective))
        assert b.certificate in ("lagrangian", "search", "mip") and a.certificate in (
            "lp",
            "lagrangian",
            "search",
            "mip",
        )
        assert a.dual_bound >= a.objective and b.dual_bound >= b.objective
        if "mip" in (a.certificate, b.certificate):
            by_mip.append(inst.n_bids)
    # Only the round whose search needs more than the default budget goes to the MIP (both routes).
    assert by_mip == [257]


@given(instances(max_tasks=8, max_bids=12, coalitions=0.3))
@settings(max_examples=300, deadline=None)
def test_equals_subset_optimum_with_capacities_xor_and_coalitions(inst):
    found = lagrangian_search(inst, np.zeros(0, np.int64))
    assert found.complete and inst.is_feasible(found.winners)
    best = subset_optimum(inst)
    assert inst.welfare(found.winners) == pytest.approx(best, rel=1e-9, abs=1e-9)
    assert found.bound >= best - 1e-9 * max(1.0, best)


@given(instances(max_tasks=8, max_bids=12, coalitions=0.3))
@settings(max_examples=150, deadline=None)
def test_tie_rule_optimum_is_tied_with_the_best(inst):
    found = lagrangian_search(inst, np.zeros(0, np.int64), tie_tol=TIE_TOL)
    best = subset_optimum(inst)
    assert found.complete and inst.is_feasible(found.winners)
    assert inst.welfare(found.winners) >= best - TIE_TOL * max(1.0, best) - 1e-12


def test_seeded_coalition_instances_against_highs():
    mip = HighsOracle(warm_start=False)
    for inst in random_instances(150, seed=2323, n_tasks=(4, 30), n_bids=(10, 120), coalitions=0.3, n_agents=5):
        found = lagrangian_search(inst, incumbent_of(inst))
        assert found.complete
        assert inst.welfare(found.winners) == pytest.approx(mip.solve(inst).objective, rel=1e-9, abs=1e-9)


def lex_greatest_tied(inst: WDPInstance) -> list[int]:
    """The tie rule by brute force: among every allocation within TIE_TOL of the optimum, the one with the
    lexicographically greatest indicator vector (x_0, x_1, ...)."""
    best = subset_optimum(inst)
    m = inst.n_bids
    tied = []
    for mask in range(1 << m):
        w = np.array([j for j in range(m) if mask >> j & 1], dtype=np.int64)
        if inst.is_feasible(w) and inst.welfare(w) >= best - TIE_TOL * max(1.0, best):
            tied.append(tuple(int(mask >> j & 1) for j in range(m)))
    top = max(tied)
    return [j for j in range(m) if top[j]]


def test_tie_rule_on_hand_made_ties():
    # Three pairwise-overlapping pairs all worth 2.0: three optima; bid 0 is in one of them, so it wins.
    triangle = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.0), (0, [0, 2], 2.0)])
    # A bundle worth exactly the sum of its parts: {0, 1} (1.0 + 2.0) and {2} (3.0); bid 0 wins.
    parts = WDPInstance.from_bids(2, [(1, [0], 1.0), (1, [1], 2.0), (1, [0, 1], 3.0), (0, [0, 1], 2.5)])
    # Reversed: the bundle first, so the bundle wins.
    bundle_first = WDPInstance.from_bids(2, [(1, [0, 1], 3.0), (1, [0], 1.0), (1, [1], 2.0)])
    # Capacity: agent 0 (1 s) holds one of its three 1-s bids (2.0 each) with agent 1's own bid 3 (3.0 in all),
    # or the joint bid 4 (1 s of each) alone (2.0): three tied optima, and bid 0 wins.
    capacity = WDPInstance.from_bids(
        4,
        [
            Bid(0, [0], 2.0, 1.0),
            Bid(0, [1], 2.0, 1.0),
            Bid(0, [2], 2.0, 1.0),
            Bid(1, [3], 1.0, 1.0),
            Bid(0, [3], 2.0, 1.0, partners=(1,)),
        ],
        capacities=[1.0, 1.0],
    )
    # Equal to the last bit only after rounding: 0.1 + 0.2 against 0.3 (a tie within TIE_TOL).
    rounding = WDPInstance.from_bids(2, [(0, [0, 1], 0.3), (1, [0], 0.1), (1, [1], 0.2)])
    # 1e-7 apart (relative) is no tie: the better allocation wins although bid 0 is not in it.
    near = WDPInstance.from_bids(2, [(0, [0, 1], 3.0), (1, [0], 1.0), (1, [1], 2.0000003)])
    expected = {triangle: [0], parts: [0, 1], bundle_first: [0], capacity: [0, 3], rounding: [0], near: [1, 2]}
    for inst, winners in expected.items():
        assert lex_greatest_tied(inst) == winners
        best = subset_optimum(inst)
        for incumbent in ([], *([j] for j in range(inst.n_bids) if inst.is_feasible(np.array([j])))):
            found = lagrangian_search(inst, np.array(incumbent, dtype=np.int64), tie_tol=TIE_TOL)
            assert found.complete
            if inst.welfare(np.array(incumbent, dtype=np.int64)) < best - TIE_TOL:  # a search: the rule decides
                assert found.winners.tolist() == winners
            else:  # an optimal incumbent (to the last bit or not): kept if the root bound proves it, else the rule's
                assert found.winners.tolist() in (winners, incumbent)
        result, _ = HighsOracle().check(inst, np.array([inst.n_bids - 1]) if inst is not capacity else np.array([4]))
        assert result.winners.tolist() == winners and result.status == OPTIMAL


@given(instances(max_tasks=6, max_bids=11, coalitions=0.3))
@settings(max_examples=150, deadline=None)
def test_tie_rule_equals_brute_force(inst):
    found = lagrangian_search(inst, np.zeros(0, np.int64), tie_tol=TIE_TOL)
    assert found.winners.tolist() == lex_greatest_tied(inst)


def test_without_ties_any_optimum_will_do_and_the_incumbent_is_kept_when_optimal():
    triangle = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.0), (0, [0, 2], 2.0)])
    found = lagrangian_search(triangle, np.array([2]))
    assert found.winners.tolist() == [2] and found.complete
    result, lp = HighsOracle(enumeration=EnumerationLimits(tie_tol=0.0)).check(triangle, np.array([2]))
    assert (result.winners.tolist(), result.objective, lp) == ([2], 2.0, 3.0)
    assert result.certificate in ("lagrangian", "search")


def test_root_bound_certifies_what_the_lp_cannot():
    # One agent with 60 s: tasks of 40 s worth 4.0 and 3.0, a 20-s task worth 1.0. The LP takes the 4.0 and half
    # of the 3.0 (5.5); the knapsack holds 4.0 + 1.0 = 5.0 at most, which the incumbent has.
    inst = WDPInstance.from_bids(3, [Bid(0, [0], 4.0, 40.0), Bid(0, [1], 3.0, 40.0), Bid(0, [2], 1.0, 20.0)], [60.0])
    result, lp = HighsOracle().check(inst, np.array([0, 2]))
    assert lp == pytest.approx(5.5) and lp > 5.0 + CERTIFY_TOL * 5.0
    assert (result.certificate, result.winners.tolist(), result.objective) == ("lagrangian", [0, 2], 5.0)
    assert result.dual_bound == pytest.approx(5.0, rel=1e-12)


def test_node_limit_hands_the_round_to_highs(rounds):
    inst = next(inst for inst, _, _ in rounds if lagrangian_search(inst, incumbent_of(inst)).nodes > 3)
    incumbent = incumbent_of(inst)
    assert not lagrangian_search(inst, incumbent, max_nodes=1).complete
    result, _ = HighsOracle(search=SearchLimits(max_nodes=1)).check(inst, incumbent)
    assert result.certificate == "mip" and result.status == OPTIMAL
    assert result.objective == pytest.approx(HighsOracle().check(inst, incumbent)[0].objective, rel=1e-9)
    with pytest.raises(ValueError, match="max_nodes"):
        SearchLimits(max_nodes=0)
    with pytest.raises(ValueError, match="max_work"):
        SearchLimits(max_work=0)
    with pytest.raises(ValueError, match="tie_tol"):
        SearchLimits(tie_tol=0.0)


def test_default_budget_hands_a_large_round_to_highs_and_stays_exact(rounds):
    # The logged 1.5x round (257 bids) whose search needs 545 nodes, more bid visits than the default budget: the
    # default oracle hands it to HiGHS's MIP (certificate "mip"), which proves the optimum the unbounded search
    # finds and the run logged; with a budget that covers its nodes the search proves it itself.
    inst, logged, _ = next(r for r in rounds if r[0].n_bids == 257)
    incumbent = incumbent_of(inst)
    unbounded = lagrangian_search(inst, incumbent)
    assert unbounded.certificate == "search" and unbounded.nodes * inst.n_bids > DEFAULT_WORK
    assert not lagrangian_search(inst, incumbent, max_work=DEFAULT_WORK).complete
    optimum = inst.welfare(unbounded.winners)
    assert optimum == pytest.approx(logged, rel=1e-9) and optimum > inst.welfare(incumbent) + 1e-6
    for ties in (EnumerationLimits(tie_tol=0.0), EnumerationLimits()):  # the other methods', the exact method's
        result, lp = HighsOracle(enumeration=ties).check(inst, incumbent)
        assert (result.certificate, result.status) == ("mip", OPTIMAL)
        assert result.objective == pytest.approx(optimum, rel=1e-9) and inst.is_feasible(result.winners)
        assert optimum - 1e-9 * optimum <= result.dual_bound <= lp + 1e-9 * lp
    roomy = HighsOracle(enumeration=EnumerationLimits(tie_tol=0.0), search=SearchLimits(max_work=inst.n_bids * 10**4))
    result, _ = roomy.check(inst, incumbent)
    assert result.certificate == "search" and result.objective == pytest.approx(optimum, rel=1e-9)
