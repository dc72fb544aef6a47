"""The fatigue-priced auction (paper_barrier): the barrier's cost at known peaks, the bids it prices, a hand-solved
round in which a tired operator loses to a robot the bundle that paper gives the operator, and its parameters read
from the scenario (the limit the shield's)."""

from __future__ import annotations

import math
from itertools import pairwise

import pytest

from fatigue_auction.allocators import ALLOCATORS
from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.allocators.bids import BarrierConfig, BidConfig, BidWeights, FatigueBarrier, human_bid_valued
from fatigue_auction.allocators.round_builder import BidderView, Pricing, RoundBuilder, TaskView
from fatigue_auction.twin.episode_config import EpisodeOptions
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.methods import allocator_of, barrier_of, check_method
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

W = BidWeights(0.6, 0.4, 0.5, 0.5)
CFG = BidConfig("fatigue_aware", 3, 4, 1.5, 0.01, 10.0, 1000.0, 0.3, 1.5)
BARRIER = FatigueBarrier(weight=1.0, onset=0.30, limit=0.39)


@pytest.mark.parametrize(
    ("peak", "cost"),
    [
        (0.20, 0.0),  # below the onset: free
        (0.30, 0.0),  # at the onset
        (0.36, math.log(3.0)),  # ln((0.39 - 0.30) / (0.39 - 0.36))
        (0.38, math.log(9.0)),
        (0.39 - 0.09 / math.e, 1.0),  # 1 - 1/e of the way: the weight
        (0.39, math.inf),  # at the limit: cannot win
        (0.55, math.inf),
        (math.nan, math.inf),
    ],
)
def test_the_barrier_at_known_peaks(peak, cost):
    assert BARRIER.cost(peak) == pytest.approx(cost, rel=1e-12, abs=1e-15)


def test_the_barrier_rises_steeply_towards_the_limit():
    peaks = [0.30 + 0.09 * k / 100 for k in range(100)]
    costs = [BARRIER.cost(p) for p in peaks]
    assert all(b > a for a, b in pairwise(costs))  # increasing from the onset on
    slopes = [b - a for a, b in pairwise(costs)]
    assert all(b > a for a, b in pairwise(slopes))  # convex: ever steeper


def test_the_barrier_is_in_the_human_bids_fatigue_term():
    # value 1.5, fatigue after the tasks 0.33 and 0.36 (peak 0.36), complexities 1 and 2: by hand.
    plain = human_bid_valued(3.0, [1, 2], 0.3, [0.33, 0.36], W, CFG)
    priced = human_bid_valued(3.0, [1, 2], 0.3, [0.33, 0.36], W, CFG, BARRIER)
    assert plain.bid == pytest.approx(3.0 - 0.5 * 0.69 - 0.5 * 3 / 2)
    assert priced.bid == pytest.approx(plain.bid - math.log(3.0))
    assert priced.terms[4] == pytest.approx(0.5 * 0.69 + math.log(3.0))
    assert not math.isfinite(human_bid_valued(3.0, [0], 0.3, [0.39], W, CFG, BARRIER).bid)


def one_task_round(fatigue_after: float, barrier: FatigueBarrier | None) -> tuple[list[AgentKind], list[int]]:
    """One 10 s task at station "a", a human (agent 0) and a robot (agent 1) both there and idle, at t = 0. The
    robot's bid: 1.5 - 0.6 x 10 s / 10 s - 0.4 x 1000 J / 1000 J = 0.5. The human's (complexity 0): 1.5 - 0.5 x
    the predicted fatigue after it, less the barrier's cost. Returns the kinds of the agents and the winners'
    agents of paper's greedy."""
    task = TaskView(0, "a", "a", 0, 0.0, 0.0, 0, 10.0, 10.0, {"grip": 0.2})
    bidders = [BidderView(0, AgentKind.HUMAN, 0, "a", 60.0, True), BidderView(1, AgentKind.ROBOT, 0, "a", 60.0, True)]
    pricing = Pricing(
        robot_plan=lambda robot, station, work_s, start: (10.0, 1000.0),
        walk_time=lambda human, station, start: 0.0,
        human_work=lambda index, drawn: drawn,
        station_distance=lambda pose, op: 10.0,
        fatigue_now=lambda index: fatigue_after - 0.01,
        predict_fatigue=lambda index, plans: [[fatigue_after] for _ in plans],
    )
    rnd = RoundBuilder(W, CFG, barrier).build(0.0, [task], bidders, [], pricing)
    assert rnd is not None
    bids = {rnd.bid_agent[j]: b.bid for j, b in enumerate(rnd.bids)}
    assert bids[1] == pytest.approx(0.5)
    expected = 1.5 - 0.5 * fatigue_after - (0.0 if barrier is None else barrier.cost(fatigue_after))
    if expected > 0:
        assert bids[0] == pytest.approx(expected)
    else:
        assert 0 not in bids  # a bid of no value is not offered
    winners = ALLOCATORS["paper"](rnd.instance).winners.tolist()
    return [b.kind for b in bidders], [rnd.bid_agent[j] for j in winners]


def test_a_tired_operator_loses_to_the_robot_the_task_paper_gives_the_operator():
    # Predicted peak 0.36: paper's human bid 1.32 beats the robot's 0.5; with the barrier, 1.32 - ln 3 = 0.22 loses.
    assert one_task_round(0.36, None)[1] == [0]
    assert one_task_round(0.36, BARRIER)[1] == [1]
    # Near the limit the operator does not bid at all: 1.5 - 0.19 - ln 9 < 0.
    assert one_task_round(0.38, BARRIER)[1] == [1]
    # A rested operator (peak 0.25, below the onset) wins it under both.
    assert one_task_round(0.25, None)[1] == one_task_round(0.25, BARRIER)[1] == [0]


def test_the_method_is_papers_greedy_on_barrier_priced_bids():
    assert allocator_of("paper_barrier") == "paper" and allocator_of("los") == "los"
    check_method("paper_barrier")
    check_method("paper_barrier+shield")


def test_its_parameters_come_from_the_scenario_and_its_limit_from_the_shield():
    shift = load_scenario("shift")
    assert barrier_of(shift, "paper") is None
    assert barrier_of(shift, "paper_barrier") == FatigueBarrier(1.0, 0.30, 0.39)  # red 0.40 - margin 0.01
    moved = shift.with_overrides({"barrier.weight": 2.0, "shield.margin": 0.02, "semaphore.red_min": 0.45})
    assert barrier_of(moved, "paper_barrier") == FatigueBarrier(2.0, 0.30, 0.43)
    ep = Episode(moved, EpisodeOptions(method="paper_barrier+shield", cycles=10))
    assert ep.barrier == FatigueBarrier(2.0, 0.30, 0.43) and ep.shield is not None
    assert Episode(shift, EpisodeOptions(method="paper", cycles=10)).barrier is None
    with pytest.raises(ScenarioError, match=r"barrier\.onset: must lie below the shield's limit 0\.39"):
        barrier_of(shift.with_overrides({"barrier.onset": 0.39}), "paper_barrier")
    with pytest.raises(ScenarioError, match=r"barrier\.weight: must be finite and > 0"):
        shift.with_overrides({"barrier.weight": 0.0}).section("barrier", BarrierConfig)
    with pytest.raises(ScenarioError, match=r"bids\.model"):
        barrier_of(shift.with_overrides({"bids.model": "paper_literal"}), "paper_barrier")
