"""The bidding fast paths give what the plain paths give: the round builder's kept structure, the trusted
instance constructor, the plain-Python baseline rule and the workflow's kept ready set."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from wdp_strategies import instances

from fatigue_auction.allocators.agents import AgentKind, agent_id, kind_of
from fatigue_auction.allocators.baseline import baseline_assign
from fatigue_auction.allocators.bids import BidConfig, BidWeights, PricedBid, robot_costs
from fatigue_auction.allocators.bundles import candidate_bundles
from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.allocators.round_builder import BidderView, Pricing, RoundBuilder, TaskView
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig

W = BidWeights(0.6, 0.4, 0.5, 0.5)
CFG = BidConfig("fatigue_aware", 3, 4, 1.5, 0.01, 10.0, 1000.0, 0.3, 1.5)
STATIONS = ["a", "b", "c"]
REGIONS = ["grip", "shoulder"]
HUMAN, ROBOT = AgentKind.HUMAN, AgentKind.ROBOT


def fresh_round(tasks, bidders, human_stations, config, pricing, now):
    """A round priced from scratch: a new builder's first round."""
    return RoundBuilder(W, config).build(now, tasks, bidders, human_stations, pricing)


def value_by_hand(waited, config):
    return sum(config.value_base + config.value_wait_per_s * max(0.0, w) for w in waited)


def robot_bid_by_hand(waited, time_s, energy_j, distances, weights, config):
    """The robot's bid as the design writes it (robot cost = w1 time/time_ref + w2 energy/energy_ref + proximity;
    the paper's literal model maximises the cost itself), computed here without allocators.bids."""
    time_term = weights.w1 * time_s / config.time_ref_s
    energy_term = weights.w2 * energy_j / config.energy_ref_j
    if config.model == "paper_literal":
        return PricedBid(time_term + energy_term, (0.0, time_term, energy_term, 0.0, 0.0, 0.0))
    value = value_by_hand(waited, config)
    proximity = config.proximity_weight * sum(max(0.0, 1.0 - d / config.proximity_radius_m) for d in distances)
    return PricedBid(value - time_term - energy_term - proximity, (value, time_term, energy_term, proximity, 0.0, 0.0))


def human_bid_by_hand(waited, complexity, fatigue_now, fatigue_after, weights, config):
    """The human's bid as the design writes it (human cost = sum over tasks of w3 predicted fatigue + w4 c/2;
    the literal model: w3 f_now + w4 c per task), computed here without allocators.bids."""
    if config.model == "paper_literal":
        fatigue_term = weights.w3 * fatigue_now * len(complexity)
        complexity_term = weights.w4 * float(sum(complexity))
        return PricedBid(fatigue_term + complexity_term, (0.0, 0.0, 0.0, 0.0, fatigue_term, complexity_term))
    value = value_by_hand(waited, config)
    fatigue_term = weights.w3 * float(sum(fatigue_after))
    complexity_term = weights.w4 * float(sum(complexity)) / 2.0
    return PricedBid(value - fatigue_term - complexity_term, (value, 0.0, 0.0, 0.0, fatigue_term, complexity_term))


def _arrays(inst: WDPInstance) -> list:
    return [inst.n_tasks, inst.n_agents] + [
        getattr(inst, name).tolist()
        for name in ("bid_agent", "bid_ptr", "bid_tasks", "values", "durations", "capacities", "xor_group")
    ]


@settings(max_examples=150, deadline=None)
@given(instances(xor=False))
def test_trusted_instance_equals_the_validated_one(inst):
    copies = [
        np.array(getattr(inst, name))
        for name in ("bid_agent", "bid_ptr", "bid_tasks", "values", "durations", "capacities")
    ]
    fast = WDPInstance.trusted(inst.n_tasks, inst.n_agents, *copies)
    assert _arrays(fast) == _arrays(inst)
    assert fast.n_groups == inst.n_groups == 0
    assert all(not getattr(fast, name).flags.writeable for name in ("bid_agent", "values", "xor_group"))
    winners = np.arange(min(1, inst.n_bids))
    assert fast.violations(winners) == inst.violations(winners)


class FakeCell:
    """Pricing callbacks with hand-made geometry; robot plans depend on (start, station, work) only."""

    def __init__(self, reach=("a", "b", "c")):
        self.reach = set(reach)
        self.calls = 0

    def pricing(self, fatigue: dict[int, float]) -> Pricing:
        def robot_plan(robot, station, work_s, start):
            self.calls += 1
            if station not in self.reach:
                return None
            travel = 0.0 if start == station else 1.0 + 0.5 * STATIONS.index(station)
            return travel + work_s, 50.0 * travel + 100.0 * (travel + work_s)

        def predict(index, plans):
            # Fatigue grows with loaded work, as the FMU look-ahead would say (prefixes agree).
            out = []
            for plan in plans:
                f, after = fatigue[index], []
                for _walk, loads, work in plan:
                    f = min(1.0, f + 0.01 * work * max(loads.values(), default=0.0))
                    after.append(f)
                out.append(after)
            return out

        return Pricing(
            robot_plan=robot_plan,
            walk_time=lambda human, station, start: 0.0 if start == station else 2.0,
            human_work=lambda index, drawn: drawn * (1.0 + 0.5 * fatigue[index]),
            station_distance=lambda pose, op: abs(STATIONS.index(pose) - STATIONS.index(op)) * 0.7,
            fatigue_now=lambda index: fatigue[index],
            predict_fatigue=predict,
        )


def _tasks(draw_spec) -> list[TaskView]:
    views = []
    for i, (hs, rs, product, complexity, human_s, robot_s, ready) in enumerate(draw_spec):
        views.append(
            TaskView(
                id=10 + i,
                human_station=STATIONS[hs] if hs >= 0 else "",
                robot_station=STATIONS[rs] if rs >= 0 else "",
                product=product,
                order=float(i),
                ready_t=ready,
                complexity=complexity,
                human_s=human_s,
                robot_work_s=robot_s,
                loads={REGIONS[complexity % 2]: 0.1 + 0.05 * complexity},
            )
        )
    return views


task_specs = st.lists(
    st.tuples(
        st.integers(-1, 2),
        st.integers(-1, 2),
        st.integers(0, 2),
        st.integers(0, 2),
        st.sampled_from([2.0, 4.0, 6.0]),
        st.sampled_from([3.0, 5.0]),
        st.sampled_from([0.0, 1.0, 2.5]),
    ),
    min_size=1,
    max_size=6,
).filter(lambda specs: all(hs >= 0 or rs >= 0 for hs, rs, *_ in specs))


def _reference_round(tasks, bidders, human_stations, weights, config, pricing, now):
    """Every (bidder, bundle) priced on its own, as the round was first written: (agent, ids, bid, duration)."""
    out = []
    for kind in (HUMAN, ROBOT):
        station = (lambda t: t.human_station) if kind is HUMAN else (lambda t: t.robot_station)
        eligible = [t for t in tasks if station(t)]
        if not eligible:
            continue
        stations = sorted({station(t) for t in eligible})
        combos = candidate_bundles(
            [stations.index(station(t)) for t in eligible],
            [t.product for t in eligible],
            [t.order for t in eligible],
            config.bundle_size,
            config.group_limit,
        )
        for bidder in (b for b in bidders if b.kind == kind):
            for combo in combos:
                bundle = [eligible[i] for i in combo]
                waited = [now - t.ready_t for t in bundle]
                at, duration = bidder.start_station, 0.0
                if kind is ROBOT:
                    energy = 0.0
                    plans = []
                    for t in bundle:
                        plans.append(pricing.robot_plan(bidder.slot, t.robot_station, t.robot_work_s, at))
                        at = t.robot_station
                    if any(p is None for p in plans):
                        continue
                    for p in plans:
                        duration += p[0]
                        energy += p[1]
                    distances = [
                        min((pricing.station_distance(t.robot_station, o) for o in human_stations), default=np.inf)
                        for t in bundle
                    ]
                    bid = robot_bid_by_hand(waited, duration, energy, distances, weights, config)
                else:
                    plan = []
                    for t in bundle:
                        walk = pricing.walk_time(bidder.slot, t.human_station, at)
                        work = pricing.human_work(bidder.index, t.human_s)
                        plan.append((walk, t.loads, work))
                        duration += walk + work
                        at = t.human_station
                    after = (
                        [0.0] * len(plan)
                        if config.model == "paper_literal"
                        else pricing.predict_fatigue(bidder.index, [plan])[0]
                    )
                    bid = human_bid_by_hand(
                        waited,
                        [t.complexity for t in bundle],
                        pricing.fatigue_now(bidder.index),
                        after,
                        weights,
                        config,
                    )
                if not (bid.bid > 0 and np.isfinite(bid.bid)):
                    continue
                if duration <= bidder.capacity_s + 1e-9:
                    out.append((bidder.index, tuple(t.id for t in bundle), bid, duration))
                elif bidder.idle and len(bundle) == 1:  # a lone long task takes an idle bidder's whole capacity
                    out.append((bidder.index, tuple(t.id for t in bundle), bid, bidder.capacity_s))
    return out


@settings(max_examples=100, deadline=None)
@given(
    task_specs,
    st.sampled_from(["a", "b", "c"]),
    st.sampled_from(["a", "b", "c"]),
    st.lists(st.sampled_from(["a", "b"]), max_size=1),
    st.sampled_from(["fatigue_aware", "paper_literal"]),
    st.tuples(st.booleans(), st.booleans()),
)
def test_kept_structure_prices_like_a_fresh_round(specs, human_at, robot_at, human_stations, model, idle):
    """Rounds priced by one builder over changing time, fatigue, capacity and idleness equal rounds priced
    afresh, and their instances pass the validating constructor unchanged."""
    config = BidConfig(model, 3, 4, 1.5, 0.01, 10.0, 1000.0, 0.3, 1.5)
    tasks = _tasks(specs)
    builder, cell = RoundBuilder(W, config), FakeCell(reach=("a", "b"))
    for k, (now, f, caps) in enumerate(
        [(3.0, 0.2, (12.0, 30.0)), (3.1, 0.25, (11.0, 28.0)), (3.2, 0.3, (4.0, 9.0)), (3.3, 0.3, (30.0, 2.0))]
    ):
        bidders = [
            BidderView(0, HUMAN, 0, human_at, caps[0], idle[0] != (k == 2)),
            BidderView(1, ROBOT, 0, robot_at, caps[1], idle[1]),
        ]
        pricing = cell.pricing({0: f})
        kept = builder.build(now, tasks, bidders, human_stations, pricing)
        fresh = fresh_round(tasks, bidders, human_stations, config, pricing, now)
        reference = _reference_round(tasks, bidders, human_stations, W, config, pricing, now)
        if fresh is None:
            assert kept is None and not reference
            continue
        assert list(zip(fresh.bid_agent, fresh.bid_tasks, fresh.bids, fresh.durations, strict=True)) == reference
        assert (kept.task_ids, kept.bid_agent, kept.bid_tasks, kept.bids, kept.durations) == (
            fresh.task_ids,
            fresh.bid_agent,
            fresh.bid_tasks,
            fresh.bids,
            fresh.durations,
        )
        assert _arrays(kept.instance) == _arrays(fresh.instance)
        i = kept.instance
        assert i.n_groups == 0 and not any(
            getattr(i, name).flags.writeable
            for name in ("bid_agent", "bid_ptr", "bid_tasks", "values", "durations", "capacities", "xor_group")
        )
        validated = WDPInstance(
            i.n_tasks, i.n_agents, i.bid_agent, i.bid_ptr, i.bid_tasks, i.values, i.durations, i.capacities, i.xor_group
        )
        assert _arrays(validated) == _arrays(i)


def test_round_by_hand_and_structure_kept_until_it_changes():
    # Two tasks at station a (same product), one robot-only at b; the human at a, the robot at b.
    tasks = [
        TaskView(0, "a", "a", 0, 0.0, 0.0, 1, 4.0, 3.0, {"grip": 0.2}),
        TaskView(1, "a", "", 0, 1.0, 1.0, 0, 2.0, 0.0, {"shoulder": 0.1}),
        TaskView(2, "", "b", 1, 2.0, 1.0, 0, 0.0, 5.0, {}),
    ]
    bidders = [BidderView(0, HUMAN, 0, "a", 15.0), BidderView(1, ROBOT, 0, "b", 30.0)]
    cell = FakeCell()
    pricing = cell.pricing({0: 0.2})
    builder = RoundBuilder(W, CFG)
    rnd = builder.build(2.0, tasks, bidders, ["a"], pricing)
    now_wait = [2.0, 1.0, 1.0]
    # Human bundles: (0,), (1,), (0, 1); robot bundles: (0,), (2,) (task 1 is the human's only).
    assert rnd.bid_tasks == [(0,), (1,), (0, 1), (0,), (2,)]
    assert rnd.bid_agent == [0, 0, 0, 1, 1]
    work0, work1 = 4.0 * (1.0 + 0.5 * 0.2), 2.0 * (1.0 + 0.5 * 0.2)
    f0 = min(1.0, 0.2 + 0.01 * work0 * 0.2)
    assert rnd.bids[0] == human_bid_by_hand([now_wait[0]], [1], 0.2, [f0], W, CFG)
    assert rnd.durations[2] == 0.0 + work0 + 0.0 + work1
    travel = 1.0  # robot from b to a
    assert rnd.bids[3] == robot_bid_by_hand(
        [now_wait[0]], travel + 3.0, 50 * travel + 100 * (travel + 3.0), [0.0], W, CFG
    )
    assert rnd.bids[4].bid == pytest.approx(value_by_hand([1.0], CFG) - sum(robot_costs(5.0, 500.0, [0.7], W, CFG)))
    calls = cell.calls
    # Same structure a cycle later: no robot plan asked again; the values follow the waiting time.
    later = builder.build(2.5, tasks, [b._replace(capacity_s=b.capacity_s - 0.5) for b in bidders], ["a"], pricing)
    assert cell.calls == calls
    assert later.bids[4].bid == pytest.approx(rnd.bids[4].bid + 0.5 * CFG.value_wait_per_s)
    # A bidder moving changes the structure: priced again.
    builder.build(2.6, tasks, [bidders[0], bidders[1]._replace(start_station="a")], ["a"], pricing)
    assert cell.calls > calls


def test_bidder_starting_from_its_current_place_is_priced_every_round():
    tasks = [TaskView(0, "", "a", 0, 0.0, 0.0, 0, 0.0, 3.0, {})]
    bidders = [BidderView(0, ROBOT, 0, None, 30.0)]
    cell = FakeCell()
    builder = RoundBuilder(W, CFG)
    for now in (1.0, 1.1):
        builder.build(now, tasks, bidders, [], cell.pricing({}))
    assert cell.calls == 2


def test_bad_capacity_from_the_twin_is_named():
    tasks = [TaskView(0, "", "a", 0, 0.0, 0.0, 0, 0.0, 3.0, {})]
    bidders = [BidderView(0, ROBOT, 0, "a", 30.0), BidderView(1, HUMAN, 0, "a", -2.0)]
    with pytest.raises(ValueError, match="agent 1: capacity must be >= 0"):
        fresh_round(tasks, bidders, [], CFG, FakeCell().pricing({1: 0.2}), 1.0)
    with pytest.raises(ValueError, match=r"bidder indices must be 0\.\.1"):
        fresh_round(tasks, [bidders[0], bidders[1]._replace(index=3)], [], CFG, FakeCell().pricing({3: 0.2}), 1.0)


def _baseline_reference(task_kind, order, durations, agent_kind, capacity, idle):
    """The rule on numpy arrays, as first written (with the idle agents' lone long task)."""
    durations = np.asarray(durations, float)
    left = np.asarray(capacity, float).copy()
    kinds = np.asarray(agent_kind)
    queues = {a: [] for a in range(len(kinds))}
    for i in np.argsort(np.asarray(order, float), kind="stable"):
        own = np.flatnonzero(kinds == task_kind[i])
        candidates = [a for a in own if durations[a, i] <= left[a] + 1e-12] or [
            a for a in own if idle[a] and not queues[int(a)] and np.isfinite(durations[a, i])
        ]
        if not candidates:
            continue
        a = max(candidates, key=lambda c: (left[c], -c))
        queues[int(a)].append(int(i))
        left[a] = max(0.0, left[a] - durations[a, i])
    return queues


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 7).flatmap(
        lambda n: st.tuples(
            st.lists(st.integers(0, 1), min_size=n, max_size=n),
            st.lists(st.integers(0, 5), min_size=n, max_size=n),
            st.lists(
                st.lists(st.one_of(st.just(math.inf), st.floats(0.1, 20.0)), min_size=n, max_size=n),
                min_size=3,
                max_size=3,
            ),
            st.lists(st.floats(0.0, 40.0), min_size=3, max_size=3),
            st.lists(st.booleans(), min_size=3, max_size=3),
        )
    )
)
def test_baseline_rule_equals_the_numpy_reference(args):
    task_kind, order, durations, capacity, idle = args
    agent_kind = [0, 1, 1]
    assert baseline_assign(task_kind, order, durations, agent_kind, capacity, idle) == _baseline_reference(
        task_kind, order, durations, agent_kind, capacity, idle
    )
    if not any(idle):
        assert baseline_assign(task_kind, order, durations, agent_kind, capacity) == _baseline_reference(
            task_kind, order, durations, agent_kind, capacity, idle
        )


def test_a_task_longer_than_the_horizon_goes_alone_to_an_idle_agent():
    # 20 s of work against a 15 s horizon: a busy agent never gets it, an idle one gets it and nothing else.
    tasks = [TaskView(0, "a", "", 0, 0.0, 0.0, 0, 20.0, 0.0, {}), TaskView(1, "a", "", 1, 1.0, 0.0, 0, 2.0, 0.0, {})]
    pricing = FakeCell().pricing({0: 0.0})
    busy = fresh_round(tasks, [BidderView(0, HUMAN, 0, "a", 15.0, False)], [], CFG, pricing, 5.0)
    assert busy.bid_tasks == [(1,)]
    idle = fresh_round(tasks, [BidderView(0, HUMAN, 0, "a", 15.0, True)], [], CFG, pricing, 5.0)
    assert idle.bid_tasks == [(0,), (1,)] and idle.durations == [15.0, 2.0]
    assert baseline_assign([0, 0], [0, 1], [[20.0, 2.0]], [0], [15.0], [False]) == {0: [1]}
    assert baseline_assign([0, 0], [0, 1], [[20.0, 2.0]], [0], [15.0], [True]) == {0: [0]}


def test_candidate_bundles_in_positions_of_the_kind():
    # The builder maps candidate bundles over the eligible tasks back to round positions.
    tasks = [
        TaskView(0, "a", "", 0, 0.0, 0.0, 0, 2.0, 0.0, {}),
        TaskView(1, "", "b", 0, 1.0, 0.0, 0, 0.0, 2.0, {}),
        TaskView(2, "a", "b", 0, 2.0, 0.0, 0, 2.0, 2.0, {}),
    ]
    rnd = fresh_round(
        tasks,
        [BidderView(0, HUMAN, 0, "a", 100.0), BidderView(1, ROBOT, 0, "b", 100.0)],
        [],
        CFG,
        FakeCell().pricing({0: 0.0}),
        0.0,
    )
    human = [ids for a, ids in zip(rnd.bid_agent, rnd.bid_tasks, strict=True) if a == 0]
    robot = [ids for a, ids in zip(rnd.bid_agent, rnd.bid_tasks, strict=True) if a == 1]
    assert human == [tuple(2 * i for i in c) for c in candidate_bundles([0, 0], [0, 0], [0.0, 2.0], 3, 4)]
    assert robot == [tuple(1 + i for i in c) for c in candidate_bundles([0, 0], [0, 0], [1.0, 2.0], 3, 4)]


def test_pending_is_every_ready_task_in_release_order():
    """The workflow's kept ready set lists what a scan of the open products' tasks lists, in the same order."""
    wf = Workflow(WorkflowConfig.from_scenario(load_scenario()), np.random.default_rng(5))
    rng = np.random.default_rng(6)
    running: list[int] = []
    for step in range(400):
        t = step * 2.0
        wf.release_due(t)
        scanned = [i for ids in wf._open_tasks.values() for i in ids if wf.tasks[i].state == State.READY]
        assert wf.pending() == scanned
        if scanned and rng.random() < 0.6:  # start a random ready task, not always the oldest
            running.append(wf.start(scanned[int(rng.integers(len(scanned)))], "agent", t).id)
        if running and rng.random() < 0.5:
            wf.finish(running.pop(int(rng.integers(len(running)))), t)
    assert wf.products_done > 3


@settings(max_examples=60, deadline=None)
@given(task_specs, st.lists(st.lists(st.booleans(), min_size=6, max_size=6), min_size=2, max_size=5))
def test_a_builder_over_changing_tasks_prices_like_fresh_rounds(specs, pending_masks):
    """One builder over rounds whose pending tasks come and go (a structure rebuilt from kept candidate bundles
    and regroupings seen before) prices as a round built from scratch."""
    tasks = _tasks(specs)
    builder, cell = RoundBuilder(W, CFG), FakeCell(reach=("a", "b"))
    pricing = cell.pricing({0: 0.2})
    bidders = [BidderView(0, HUMAN, 0, "a", 30.0), BidderView(1, ROBOT, 0, "b", 30.0)]
    for k, mask in enumerate(pending_masks + pending_masks):  # twice: the second pass meets every grouping again
        # A mask has an entry for each of the most tasks the strategy draws (6); the first len(tasks) apply.
        pending = [t for t, keep in zip(tasks, mask, strict=False) if keep] or tasks
        kept = builder.build(3.0 + 0.1 * k, pending, bidders, ["a"], pricing)
        fresh = fresh_round(pending, bidders, ["a"], CFG, pricing, 3.0 + 0.1 * k)
        if fresh is None:
            assert kept is None
            continue
        assert (kept.task_ids, kept.bid_agent, kept.bid_tasks, kept.bids, kept.durations) == (
            fresh.task_ids,
            fresh.bid_agent,
            fresh.bid_tasks,
            fresh.bids,
            fresh.durations,
        )
        assert _arrays(kept.instance) == _arrays(fresh.instance)


def test_regrouped_tasks_get_their_own_candidate_bundles():
    """Two rounds whose tasks fall on the same stations but into other products get other bundles."""
    # (human station, robot station, product, complexity, human s, robot s, ready)
    t0, t1, t2 = _tasks([(0, 0, 0, 0, 2.0, 3.0, 0.0), (1, 1, 0, 0, 2.0, 3.0, 0.0), (1, 1, 1, 0, 2.0, 3.0, 0.0)])
    builder, pricing = RoundBuilder(W, CFG), FakeCell().pricing({0: 0.2})
    bidders = [BidderView(0, HUMAN, 0, "a", 30.0), BidderView(1, ROBOT, 0, "a", 30.0)]
    for pending in ([t0, t1], [t0, t2], [t0, t1]):
        kept = builder.build(3.0, pending, bidders, [], pricing)
        fresh = fresh_round(pending, bidders, [], CFG, pricing, 3.0)
        assert (kept.bid_agent, kept.bid_tasks, kept.bids) == (fresh.bid_agent, fresh.bid_tasks, fresh.bids)
    assert (10, 11) in fresh.bid_tasks and (10, 12) not in fresh_round(
        [t0, t2], bidders, [], CFG, pricing, 3.0
    ).bid_tasks


@given(st.sampled_from(list(AgentKind)), st.integers(0, 10_000))
def test_agent_ids_name_their_kind(kind, slot):
    assert kind_of(agent_id(kind, slot)) is kind and agent_id(kind, slot) == f"{kind.value}{slot}"


@pytest.mark.parametrize("bad", ["human", "robotx", "pedestal1", "operator0", ""])
def test_a_string_that_is_no_agent_id_is_refused(bad):
    with pytest.raises(ValueError, match="is not an agent id"):
        kind_of(bad)


def test_a_joint_bid_by_hand():
    """A task a human and a robot may do together: one coalition bid of both, its duration the robot's travel,
    the human's walk and the joint work; its value less the robot's time and energy and the human's costs."""
    tasks = [TaskView(0, "a", "a", 0, 0.0, 0.0, 1, 4.0, 3.0, {"grip": 0.2}, joint_loads={"grip": 0.1}, joint_time=0.8)]
    bidders = [BidderView(0, HUMAN, 0, "a", 15.0), BidderView(1, ROBOT, 0, "b", 30.0)]
    rnd = RoundBuilder(W, CFG).build(2.0, tasks, bidders, [], FakeCell().pricing({0: 0.2}))
    assert rnd.bid_tasks == [(0,), (0,), (0,)] and rnd.bid_agent == [0, 1, 0] and rnd.bid_partner == [-1, -1, 1]
    inst = rnd.instance
    assert inst.has_coalitions and inst.agents_of(2).tolist() == [0, 1] and inst.agents_of(0).tolist() == [0]
    work = 4.0 * (1.0 + 0.5 * 0.2) * 0.8  # the human's work time now, times the joint factor
    travel, walk = 1.0, 0.0  # the robot from b to a; the human is at a
    duration = travel + walk + work
    energy = (50 * travel + 100 * travel) + 100 * (walk + work)  # travel, then standing by at its pose
    after = 0.2 + 0.01 * work * 0.1  # the fake look-ahead at the joint loads
    time_term, energy_term, _ = robot_costs(duration, energy, [], W, CFG)
    human = human_bid_by_hand([2.0], [1], 0.2, [after], W, CFG)
    assert rnd.durations[2] == pytest.approx(duration)
    assert rnd.bids[2].bid == pytest.approx(human.bid - time_term - energy_term)
    assert rnd.bids[2].terms == pytest.approx((human.terms[0], time_term, energy_term, 0.0, *human.terms[4:]))
    # The shield's look-ahead is asked for the human's plan: resting while the robot travels, then the work.
    asked = []

    def peaks(index, plans):
        asked.append((index, plans))
        return [0.3] * len(plans)

    shielded = dataclasses.replace(FakeCell().pricing({0: 0.2}), shield_peaks=peaks)
    rnd = RoundBuilder(W, CFG).build(2.0, tasks, bidders, [], shielded)
    assert rnd.peaks[0] == rnd.peaks[2] == 0.3 and math.isnan(rnd.peaks[1])
    assert asked[-1] == (0, [[(travel + walk, {"grip": 0.1}, 4.0 * 0.8)]])
