"""Bundles, bid models and the static baseline, on hand-computed numbers."""

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.allocators.baseline import baseline_assign
from fatigue_auction.allocators.bids import BidConfig
from fatigue_auction.allocators.bundles import candidate_bundles
from fatigue_auction.allocators.round_builder import BidderView, Pricing, RoundBuilder, TaskView
from fatigue_auction.twin.round_window import auction_section
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

SCENARIO = load_scenario()
W = auction_section(SCENARIO)[0]  # (the [auction] section's weights; it holds the round window too)
CFG = SCENARIO.section("bids", BidConfig)


@settings(max_examples=200, deadline=None)
@given(st.floats(-50.0, 500.0), st.lists(st.floats(-50.0, 500.0), max_size=8))
def test_task_values_are_task_value_per_task(now, ready_t):
    expected = [CFG.value_base + CFG.value_wait_per_s * max(0.0, now - r) for r in ready_t]  # as first written
    assert CFG.task_values(now, ready_t) == [CFG.task_value(now - r) for r in ready_t] == expected


def test_table_1_weights():
    assert (W.w1, W.w2, W.w3, W.w4) == (0.6, 0.4, 0.5, 0.5)


def _pricing(robot_plan=None, distances=None, fatigue_now=0.0, predicted=None) -> Pricing:
    """Hand-made measurements: robot plans, each robot pose's distance to the human (9 m unless given), the
    human's fatigue now and predicted fatigue per plan (walking takes no time, work the drawn time)."""
    distances = distances or {}
    return Pricing(
        robot_plan=robot_plan or (lambda robot, station, work_s, start: None),
        walk_time=lambda human, station, start: 0.0,
        human_work=lambda index, drawn: drawn,
        station_distance=lambda pose, station: distances.get(pose, 9.0),
        fatigue_now=lambda index: fatigue_now,
        predict_fatigue=lambda index, plans: [predicted(plan) for plan in plans],
    )


def _bids(tasks, kind, pricing, now=0.0, config=CFG, human_stations=("op",)) -> dict[tuple[int, ...], object]:
    """Per bundle (task ids), the bid of one bidder of ``kind`` in a round built by the round builder."""
    bidder = BidderView(0, kind, 0, "home", 1e6)
    rnd = RoundBuilder(W, config).build(now, tasks, [bidder], list(human_stations), pricing)
    return dict(zip(rnd.bid_tasks, rnd.bids, strict=True))


def _task(task_id, station, kind, ready_t=0.0, complexity=0, product=0):
    human, robot = (station, "") if kind is AgentKind.HUMAN else ("", station)
    return TaskView(task_id, human, robot, product, float(task_id), ready_t, complexity, 4.0, 4.0, {"shoulder": 0.1})


def test_agent_kinds_are_the_strings_the_tables_hold():
    assert [str(k) for k in AgentKind] == ["human", "robot"]
    assert AgentKind("robot") is AgentKind.ROBOT and AgentKind.HUMAN == "human"
    assert f"{AgentKind.ROBOT}{1}" == "robot1"


def test_robot_bid_by_hand():
    # One product's two tasks (a bundle) at two poses: 7.5 s and 75 J each, 0.75 m and 5 m from the human.
    tasks = [_task(0, "a", AgentKind.ROBOT, ready_t=10.0), _task(1, "b", AgentKind.ROBOT, ready_t=0.0)]
    pricing = _pricing(lambda robot, station, work_s, start: (7.5, 75.0), distances={"a": 0.75, "b": 5.0})
    b = _bids(tasks, AgentKind.ROBOT, pricing, now=10.0)[(0, 1)]
    value = 2 * CFG.value_base + CFG.value_wait_per_s * 10.0
    time_term = 0.6 * 15.0 / CFG.time_ref_s
    energy_term = 0.4 * 150.0 / CFG.energy_ref_j
    proximity = CFG.proximity_weight * (1 - 0.75 / CFG.proximity_radius_m)
    assert b.terms == pytest.approx((value, time_term, energy_term, proximity, 0.0, 0.0))
    assert b.bid == pytest.approx(value - time_term - energy_term - proximity)


def test_shared_travel_makes_a_robot_bundle_worth_more_than_its_parts():
    # Two tasks at one station: travel 3 s (and 20 J more) once in the bundle, twice as singletons.
    def plan(robot, station, work_s, start):
        return (3.0 + work_s, 100.0) if start != station else (work_s, 80.0)

    bids = _bids([_task(0, "a", AgentKind.ROBOT), _task(1, "a", AgentKind.ROBOT)], AgentKind.ROBOT, _pricing(plan))
    assert bids[(0, 1)].terms[1:3] == pytest.approx((0.6 * 11.0 / CFG.time_ref_s, 0.4 * 180.0 / CFG.energy_ref_j))
    assert bids[(0, 1)].bid > bids[(0,)].bid + bids[(1,)].bid


def test_accumulating_fatigue_makes_a_human_bundle_worth_less_than_its_parts():
    tasks = [_task(0, "s", AgentKind.HUMAN, complexity=1), _task(1, "s", AgentKind.HUMAN, complexity=1)]
    pricing = _pricing(fatigue_now=0.3, predicted=lambda plan: [0.32, 0.34][: len(plan)])
    bids = _bids(tasks, AgentKind.HUMAN, pricing)
    bundle = bids[(0, 1)].bid
    assert bundle < bids[(0,)].bid + bids[(1,)].bid
    assert bundle == pytest.approx(2 * CFG.value_base - 0.5 * (0.32 + 0.34) - 0.5 * 2 / 2)


def test_fatigue_aware_bid_falls_and_literal_bid_rises_with_fatigue():
    literal = BidConfig(**{**CFG.__dict__, "model": "paper_literal"})
    tasks = [_task(0, "s", AgentKind.HUMAN, complexity=1)]

    def bid(f, config):
        pricing = _pricing(fatigue_now=f, predicted=lambda plan: [f + 0.02])
        return _bids(tasks, AgentKind.HUMAN, pricing, config=config)[(0,)].bid

    aware = [bid(f, CFG) for f in (0.2, 0.3, 0.45)]
    lit = [bid(f, literal) for f in (0.2, 0.3, 0.45)]
    assert aware[0] > aware[1] > aware[2]
    assert lit[0] < lit[1] < lit[2]
    assert lit[0] == pytest.approx(0.5 * 0.2 + 0.5 * 1)
    assert aware[0] == pytest.approx(CFG.value_base - 0.5 * 0.22 - 0.5 * 1 / 2)


def test_bad_bid_config_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[bids]\nbundle_size = 0\n")
    with pytest.raises(ScenarioError, match=r"bids\.bundle_size: must be >= 1"):
        load_scenario(path).section("bids", BidConfig)
    path.write_text('[bids]\nmodel = "greedy"\n')
    with pytest.raises(ScenarioError, match=r"bids\.model: must be one of"):
        load_scenario(path).section("bids", BidConfig)


def test_bundles_by_hand():
    # tasks 0..3: stations A A B A, products 0 1 1 2; order 3 1 2 0.
    got = candidate_bundles([0, 0, 1, 0], [0, 1, 1, 2], [3, 1, 2, 0], k=3, group_limit=4)
    assert got[:4] == [(3,), (1,), (2,), (0,)]
    assert set(got[4:]) == {(3, 1), (3, 0), (1, 0), (3, 1, 0), (1, 2)}


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 12).flatmap(
        lambda n: st.tuples(
            st.lists(st.integers(0, 3), min_size=n, max_size=n),
            st.lists(st.integers(0, 3), min_size=n, max_size=n),
            st.permutations(list(range(n))),
            st.integers(1, 4),
            st.integers(1, 6),
        )
    )
)
def test_bundle_properties(args):
    station, product, order, k, limit = args
    got = candidate_bundles(station, product, order, k, limit)
    assert len(got) == len(set(got))
    assert sorted(b[0] for b in got if len(b) == 1) == list(range(len(station)))
    for b in got:
        assert 1 <= len(b) <= k and len(set(b)) == len(b)
        assert [order[i] for i in b] == sorted(order[i] for i in b)  # execution order
        if len(b) > 1:
            assert len({station[i] for i in b}) == 1 or len({product[i] for i in b}) == 1
    # Nothing is missing: every small subset of a group's first `limit` members is offered.
    for keys in (station, product):
        for g in set(keys):
            members = sorted((i for i in range(len(keys)) if keys[i] == g), key=lambda i: order[i])[:limit]
            for size in range(2, min(k, len(members)) + 1):
                for combo in combinations(members, size):
                    assert combo in got


def test_baseline_follows_the_rule_whatever_the_state():
    kinds = [0, 1]  # agent 0 human, agent 1 robot
    task_kind = [0, 1, 0, 1]
    durations = np.array([[10, 10, 10, 10], [5, 5, 5, 5]], float)
    q = baseline_assign(task_kind, [0, 1, 2, 3], durations, kinds, [30.0, 30.0])
    assert q == {0: [0, 2], 1: [1, 3]}
    # Capacity binds: the human takes the oldest that fits, the rest waits.
    q = baseline_assign(task_kind, [2, 1, 0, 3], durations, kinds, [15.0, 30.0])
    assert q == {0: [2], 1: [1, 3]}
