"""The exact oracle: highspy fast path against the cvxpy model, HiGHS defaults and brute force; LP bound;
honest time limits."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from wdp_strategies import brute_force_optimum, instances, random_instances

from fatigue_auction.allocators import ALLOCATORS, WDPInstance
from fatigue_auction.allocators.distributions import arbitrary, regions
from fatigue_auction.allocators.generators import cell_instance, random_instance
from fatigue_auction.oracle import OPTIMAL, TIME_LIMIT, CvxpyOracle, HighsOracle, cvxpy_solve, lp_bound
from fatigue_auction.oracle.report import gap_report


@pytest.fixture(scope="module")
def fast():
    return HighsOracle()


@pytest.fixture(scope="module")
def defaults():
    return HighsOracle(options={}, warm_start=False)


def test_witness_optima(fast):
    half = WDPInstance.from_bids(2, [(0, [0], 1.01), (1, [0, 1], 2.00)])
    r = fast.solve(half)
    assert r.status == OPTIMAL and r.winners.tolist() == [1] and r.optimum == 2.0 and r.dual_bound == pytest.approx(2.0)
    los_case = WDPInstance.from_bids(5, [(0, [0, 1, 2, 3, 4], 2.26)] + [(1, [t], 1.0) for t in range(5)])
    assert fast.solve(los_case).winners.tolist() == [1, 2, 3, 4, 5]


def test_capacity_and_xor_hand_solved(fast):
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
    r = fast.solve(inst)
    assert r.winners.tolist() == [1, 2, 3] and r.objective == pytest.approx(6.1)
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
    assert fast.solve(xor).winners.tolist() == [2] and cvxpy_solve(xor).winners.tolist() == [2]


def test_empty_instance():
    inst = WDPInstance.from_bids(3, [])
    for r in (HighsOracle().solve(inst), cvxpy_solve(inst)):
        assert r.status == OPTIMAL and r.objective == 0.0 and r.winners.size == 0
    assert lp_bound(inst) == 0.0


@settings(max_examples=120, deadline=None)
@given(instances(max_tasks=6, max_bids=9, min_bids=1))  # the empty instance: test_empty_instance
def test_highs_equals_brute_force(inst):
    r = HighsOracle().solve(inst)
    assert r.status == OPTIMAL and r.objective == pytest.approx(brute_force_optimum(inst))
    assert inst.violations(r.winners) == []


def test_highs_fast_path_equals_cvxpy_on_300_random_instances(fast):
    for inst in random_instances(300, seed=21):
        a, b = fast.solve(inst), cvxpy_solve(inst)
        assert a.status == b.status == OPTIMAL
        assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)
        assert inst.violations(a.winners) == [] and inst.violations(b.winners) == []


def tuning_instances():
    rng = np.random.default_rng(31)
    out = random_instances(150, seed=32)
    out += [
        cell_instance(int(rng.integers(2, 11)), int(rng.integers(5, 61)), rng, xor=bool(rng.integers(2)))
        for _ in range(150)
    ]
    out += [random_instance(20, 200, rng) for _ in range(5)]
    out += [random_instance(20, 60, rng, weighted=True) for _ in range(10)]
    out += [regions(16, 60, rng, max_bundle=5).instance for _ in range(5)]
    out += [arbitrary(12, 50, rng, max_bundle=5).instance for _ in range(5)]
    return out


def test_tuned_options_return_the_same_optimum_as_highs_defaults(fast, defaults):
    # FAST_OPTIONS are kept only while this holds on every test instance.
    for inst in tuning_instances():
        a, b = fast.solve(inst), defaults.solve(inst)
        assert a.status == b.status == OPTIMAL
        assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)


def test_oracle_bounds_every_allocator_and_lp_bounds_the_oracle(fast):
    for inst in random_instances(100, seed=41):
        r = fast.solve(inst)
        lp = lp_bound(inst)
        assert lp >= r.objective - 1e-7
        assert r.dual_bound >= r.objective - 1e-7
        for allocate in ALLOCATORS.values():
            assert allocate(inst).welfare <= r.objective + 1e-9


def test_lp_bound_known_value():
    # Three pairwise-overlapping pairs of a triangle: LP takes each at 1/2 (1.5 * 2.0), the IP only one.
    inst = WDPInstance.from_bids(3, [(0, [0, 1], 2.0), (0, [1, 2], 2.0), (0, [0, 2], 2.0)])
    assert lp_bound(inst) == pytest.approx(3.0)
    assert HighsOracle().solve(inst).objective == 2.0


def test_warm_start_keeps_the_optimum():
    cold = HighsOracle(warm_start=False)
    for inst in random_instances(60, seed=51):
        expected = cold.solve(inst).objective
        assert cold.solve(inst, start=ALLOCATORS["paper"](inst).winners).objective == pytest.approx(expected)
        assert HighsOracle().solve(inst).objective == pytest.approx(expected)


@pytest.fixture(scope="module")
def hard():
    # CATS "arbitrary" at 100 goods x 500 bids: HiGHS needs seconds, far beyond the limits below.
    return arbitrary(100, 500, np.random.default_rng(1)).instance


@pytest.mark.parametrize("limit", [1e-6, 0.05])
def test_time_limit_is_reported_never_a_false_optimum(hard, limit):
    for r in (HighsOracle(time_limit=limit).solve(hard), CvxpyOracle(time_limit=limit).solve(hard)):
        assert r.status == TIME_LIMIT and r.optimum is None
        if r.has_incumbent:
            assert hard.violations(r.winners) == [] and r.objective == pytest.approx(hard.welfare(r.winners))
            assert r.objective <= r.dual_bound
        else:  # cvxpy's all-zero vector without a primal solution must not pass as an allocation
            assert r.winners.size == 0 and math.isnan(r.objective)


def test_gap_report_on_a_time_limited_solve_uses_a_proven_bound(hard):
    rep = gap_report(hard, "hard", {"paper": ALLOCATORS["paper"]}, HighsOracle(time_limit=0.05).solve)
    assert rep.status == TIME_LIMIT
    # The ratio is against the tighter proven upper bound on the optimum, which is at least the incumbent:
    # it can only understate the true ratio.
    score = rep.allocators["paper"]
    assert score.ratio == pytest.approx(score.value / min(rep.dual_bound, rep.lp_bound))
    assert rep.optimum <= min(rep.dual_bound, rep.lp_bound) + 1e-6
    assert score.ratio <= score.value / rep.optimum + 1e-12
    assert rep.to_dict()["status"] == "time_limit"


def test_bad_time_limit_is_rejected():
    for oracle in (HighsOracle, CvxpyOracle):
        with pytest.raises(ValueError, match="time_limit must be > 0"):
            oracle(time_limit=0)


def test_oracles_with_different_thread_counts_coexist():
    # HiGHS sizes one worker pool per process; the oracle resizes it instead of failing the run.
    inst = random_instances(1, seed=61)[0]
    a = HighsOracle(options={"threads": 2}).solve(inst)
    b = HighsOracle().solve(inst)
    c = cvxpy_solve(inst)
    assert a.status == b.status == c.status == OPTIMAL
    assert a.objective == pytest.approx(b.objective) == pytest.approx(c.objective)


def test_lp_options_return_the_same_lp_value_as_highs_defaults():
    import highspy

    from fatigue_auction.oracle.highs import configured_highs, highs_lp
    from fatigue_auction.oracle.model import ip_arrays

    tuned = HighsOracle()
    plain = configured_highs({})
    for inst in tuning_instances():
        plain.passModel(highs_lp(inst, ip_arrays(inst), integer=False))
        plain.run()
        assert plain.getModelStatus() == highspy.HighsModelStatus.kOptimal
        assert tuned.lp_bound(inst) == pytest.approx(plain.getInfo().objective_function_value, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("route", ["search", "enumeration"])
def test_check_certifies_or_solves_and_always_returns_the_optimum(fast, route):
    """check(): the LP certificate (or the trivial one) never replaces a MIP whose optimum is higher; on the
    default route the Lagrangian search proves what the LP does not, on the earlier one (``search=None``) the
    branch and bound and HiGHS's MIP."""
    oracle = fast if route == "search" else HighsOracle(search=None)
    seen = set()
    for inst in tuning_instances():
        if inst.n_bids == 0:
            continue
        for name in ("paper", "local_search"):
            incumbent = ALLOCATORS[name](inst).winners
            result, lp = oracle.check(inst, incumbent)
            seen.add(result.certificate)
            assert result.status == OPTIMAL
            assert result.objective == pytest.approx(fast.solve(inst).objective, rel=1e-9, abs=1e-9)
            assert lp >= result.objective - 1e-7 and inst.violations(result.winners) == []
            assert result.objective == inst.welfare(result.winners)
            if result.certificate in ("lp", "all bids"):
                assert list(result.winners) == list(incumbent)
    if route == "search":
        assert {"lp", "search"} <= seen <= {"lp", "all bids", "lagrangian", "search", "mip"}
    else:
        assert {"lp", "enumeration", "mip"} <= seen
    single = WDPInstance.from_bids(2, [(0, [0, 1], 1.5)])
    result, lp = fast.check(single, np.array([0]))
    assert (result.certificate, result.objective, lp) == ("all bids", 1.5, 1.5)
    with pytest.raises(Exception, match="infeasible"):
        fast.check(WDPInstance.from_bids(1, [(0, [0], 1.0), (1, [0], 1.0)]), np.array([0, 1]))


def fresh_lp_value(inst: WDPInstance) -> float:
    """The LP relaxation from a new Highs object and the pruned model (only rows that can bind)."""
    import highspy

    from fatigue_auction.oracle.highs import LP_OPTIONS, configured_highs, highs_lp
    from fatigue_auction.oracle.model import ip_arrays

    h = configured_highs(LP_OPTIONS)
    h.passModel(highs_lp(inst, ip_arrays(inst), integer=False))
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return h.getInfo().objective_function_value


def test_updated_lp_model_gives_the_fresh_models_value_while_the_structure_repeats():
    """One structure, 60 rounds of new values, durations and capacities (finite, tight, unbounded): the kept
    model, updated in place and hot-started, must give the value of a model built from scratch."""
    from fatigue_auction.oracle.highs import ReusedLP

    rng = np.random.default_rng(7)
    bids = [
        (0, [0, 1], 0.0, 0.0),
        (0, [2], 0.0, 0.0),
        (0, [1, 2], 0.0, 0.0, 1),
        (0, [3], 0.0, 0.0, 1),
        (1, [0], 0.0, 0.0),
        (1, [1, 3], 0.0, 0.0),
        (1, [2, 3], 0.0, 0.0),
        (1, [0, 2], 0.0, 0.0, 2),
        (1, [1], 0.0, 0.0, 2),
    ]
    lp = ReusedLP()
    values = []
    for _trial in range(60):
        caps = [float(rng.choice([math.inf, 2.0, rng.uniform(1.0, 6.0)])) for _ in range(2)]
        inst = WDPInstance.from_bids(
            4,
            [(a, t, float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 2.5)), *g) for a, t, _, _, *g in bids],
            capacities=caps,
        )
        got, expected = lp.value(inst), fresh_lp_value(inst)
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)
        values.append(got)
    assert lp.models_passed == 1  # every later round was an update of the first model
    assert len(set(np.round(values, 9))) > 50  # the rounds really differ
    # A new structure (one bid fewer) is passed as a new model, and its value is right too.
    inst = WDPInstance.from_bids(
        4, [(0, [0, 1], 2.0, 1.0), (1, [1, 2], 2.5, 1.0), (1, [0, 2], 2.0, 1.0)], capacities=[1.0, 1.5]
    )
    assert lp.value(inst) == pytest.approx(fresh_lp_value(inst), rel=1e-12) and lp.models_passed == 2


def test_check_with_a_kept_lp_model_agrees_with_fresh_oracles_on_logged_like_rounds():
    """check() along a sequence with repeated structures (each instance twice, values perturbed the second
    time) gives the LP value and optimum of a new oracle per instance."""
    rng = np.random.default_rng(8)
    kept = HighsOracle()
    for base in tuning_instances()[:120]:
        for scale in (1.0, float(rng.uniform(0.8, 1.2))):
            inst = WDPInstance(  # the same structure, values perturbed from the base instance's
                base.n_tasks,
                base.n_agents,
                base.bid_agent,
                base.bid_ptr,
                base.bid_tasks,
                base.values * rng.uniform(0.9, 1.1, base.n_bids) * scale,
                base.durations,
                base.capacities,
                base.xor_group,
            )
            incumbent = ALLOCATORS["local_search"](inst).winners
            a, lp_a = kept.check(inst, incumbent)
            b, lp_b = HighsOracle().check(inst, incumbent)
            assert lp_a == pytest.approx(lp_b, rel=1e-12, abs=1e-12)
            assert a.objective == pytest.approx(b.objective, rel=1e-12)
    assert kept._lp.models_passed < 200
