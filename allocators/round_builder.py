"""One auction round's instance: candidate bundles priced from the twin's observation.

The twin measures (robot travel time and energy from the cell's trajectories, the human's predicted fatigue
from the FMU look-ahead, distances from the layout); ``allocators.bids`` weighs; the result is a plain
``WDPInstance`` plus, for every bid, who bids on which tasks and the terms behind the value, so that a
decision can be explained afterwards.

A round runs every 100 ms and nearly always prices the same pending tasks for the same bidders at the same
places as the round before; only the tasks' waiting times, the agents' capacities and the humans' fatigue
(hence human work times and fatigue predictions) move. :class:`RoundBuilder` keeps what that structure fixes
(the candidate bundles, the robot's time, energy and proximity terms, the walking times) until it changes.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import accumulate
from typing import NamedTuple

import numpy as np

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.allocators.bids import (
    BidConfig,
    BidWeights,
    FatigueBarrier,
    PricedBid,
    human_bid_valued,
    joint_bid_valued,
    robot_bid_valued,
    robot_costs,
)
from fatigue_auction.allocators.bundles import candidate_bundles
from fatigue_auction.allocators.instance import WDPInstance

# One planned task of a fatigue look-ahead: walking seconds (no load), then work seconds under per-region loads.
PlannedTask = tuple[float, Mapping[str, float], float]


@dataclass(frozen=True, eq=False)
class TaskView:
    """What a bid needs to know of one pending task. Nothing in it changes while the task is pending, so a
    caller can keep one view per task; the round builder then recognises an unchanged round by identity."""

    id: int
    human_station: str  # "" if the human may not do it
    robot_station: str  # "" if the robot may not do it
    product: int
    order: float  # execution order and age: release order (older products first, then stage)
    ready_t: float  # when it became ready: it has waited now - ready_t
    complexity: int
    human_s: float  # drawn work time for a human, before fatigue and skill
    robot_work_s: float
    loads: dict[str, float]
    # The collaborative mode, if the task allows it: the human's loads there (None: no joint mode) and the
    # factor on the human's work time. A joint bid's robot travels to its pose first; the human then walks to
    # its station and both work for the human's (shorter) work time.
    joint_loads: dict[str, float] | None = None
    joint_time: float = 1.0
    joint_station: str = ""  # the robot's pose in the joint mode (its hand-over point; "": robot_station)


class BidderView(NamedTuple):
    """An agent as a bidder: where its current work ends, how much more it may take on.

    An idle agent may bid for a single task longer than its capacity: such a bid uses the whole capacity, so
    the agent takes it alone (without this, a task longer than the commitment horizon would never be done)."""

    # The agent index in the instance (the bidders are agents 0..n-1). It shadows tuple.index, which no caller
    # uses; the master and the tests read the field by this name.
    index: int  # type: ignore[assignment]
    kind: AgentKind
    slot: int  # index among the agents of its kind (the cell's robot / human number)
    start_station: str | None
    capacity_s: float
    idle: bool = False  # runs no task


@dataclass
class RoundInstance:
    instance: WDPInstance
    task_ids: list[int]  # the workflow task id of each instance task position
    bid_agent: list[int]
    bid_tasks: list[tuple[int, ...]]  # per bid: workflow task ids in execution order
    bids: list[PricedBid]
    durations: list[float]
    # Per bid, the robot of a joint bid (its lead agent, bid_agent, is the human), -1 for a bid of one agent.
    bid_partner: list[int] = field(default_factory=list)
    # Per bid, the shield's peak fatigue over its human's bundle (NaN for a robot's bid); None without a shield.
    peaks: list[float] | None = None

    def subset(self, keep: Sequence[bool]) -> RoundInstance:
        """The round with only the bids where ``keep`` holds (e.g. the bids the shield admits)."""
        js = [j for j, k in enumerate(keep) if k]
        return RoundInstance(
            self.instance.subset(np.asarray(keep, dtype=bool)),
            list(self.task_ids),
            [self.bid_agent[j] for j in js],
            [self.bid_tasks[j] for j in js],
            [self.bids[j] for j in js],
            [self.durations[j] for j in js],
            [self.bid_partner[j] for j in js],
            None if self.peaks is None else [self.peaks[j] for j in js],
        )


@dataclass(frozen=True)
class Pricing:
    """The twin's measurement callbacks (kept as functions so this module stays free of PyBullet and fmpy).

    ``robot_plan``, ``walk_time`` and ``station_distance`` must depend on their arguments only (the cell's
    fixed geometry) when the start is a station: :class:`RoundBuilder` keeps their answers across rounds.
    """

    # (robot, station, work_s, start) -> (seconds, joules), or None when that robot cannot reach the station
    robot_plan: Callable[[int, str, float, str | None], tuple[float, float] | None]
    walk_time: Callable[[int, str, str | None], float]  # (human, station, start) -> walking seconds
    human_work: Callable[[int, float], float]  # (bidder index, drawn seconds) -> work seconds now
    station_distance: Callable[[str, str], float]  # (robot pose, human station) -> metres
    fatigue_now: Callable[[int], float]  # human bidder index -> f
    # (human bidder index, plans) -> per plan, the predicted fatigue after each of its tasks
    predict_fatigue: Callable[[int, list[list[PlannedTask]]], list[list[float]]]
    # The fatigue shield, if any: (human bidder index, plans of (walk s, loads, drawn work s)) -> per plan the
    # largest fatigue the human may reach over it (the caller adds what it must: the running task, the work
    # time it assumes). Each human bid then carries its bundle's peak (RoundInstance.peaks).
    shield_peaks: Callable[[int, list[list[PlannedTask]]], list[float]] | None = None


class _HumanBundle(NamedTuple):
    agent: int  # the bidder's agent index
    positions: tuple[int, ...]  # task positions in the round, in execution order
    ids: tuple[int, ...]
    walks: tuple[float, ...]  # walking seconds before each task
    complexity: tuple[int, ...]
    loads: tuple[dict[str, float], ...]  # the tasks' loads, for the look-ahead


class _RobotBundle(NamedTuple):
    agent: int
    positions: tuple[int, ...]
    ids: tuple[int, ...]
    time_s: float
    costs: tuple[float, float, float]  # allocators.bids.robot_costs


class _JointBundle(NamedTuple):
    """One task for a human and a robot together: the robot travels to its pose (``travel_s``, ``travel_j``),
    then the human walks to its station (``walk``) while the robot waits there, then both work."""

    agent: int  # the human's agent index (the bid's lead agent)
    partner: int  # the robot's
    positions: tuple[int]
    ids: tuple[int]
    walk: float
    travel_s: float
    travel_j: float
    standby_w: float  # the robot's power while it waits and works at its pose
    complexity: tuple[int]
    loads: dict[str, float]  # the human's loads in the joint mode


class _Layout(NamedTuple):
    """The integer side of a round's instance, fixed by which bundles keep a bid (the same round after round
    while the structure repeats): per bid its agent and task ids, and the instance's read-only int arrays."""

    bid_agent: list[int]
    bid_tasks: list[tuple[int, ...]]
    agent: np.ndarray
    ptr: np.ndarray
    positions: np.ndarray
    bid_partner: list[int]
    agent_ptr: np.ndarray | None  # the agents of each bid (CSR), when a joint bid is among them
    agents: np.ndarray | None


@dataclass
class _Structure:
    """What a round's tasks, bidders and their places fix: per bidder (by position), its priced bundles."""

    humans: list[tuple[int, list[_HumanBundle]]]
    robots: list[tuple[int, list[_RobotBundle]]]
    joints: list[tuple[int, list[_JointBundle]]]  # per human bidder (by position): its joint bundles
    human_drawn: list[tuple[int, float]]  # (position, drawn work seconds) of the tasks a human may do
    task_ids: list[int]
    ready_t: list[float]
    # per sequence of kept bundles (by identity: they live as long as the structure), its layout
    layouts: dict[tuple[int, ...], _Layout] = field(default_factory=dict)


class RoundBuilder:
    """Builds an episode's rounds, pricing again only what changes from one round to the next.

    The structure of a round is its task views (by identity), the bidders' kinds, slots and start stations,
    and the humans' stations. While it stays the same, the bundles and their geometric terms are reused; a
    round where a bidder starts from its current place (``start_station`` None) is priced afresh.
    """

    def __init__(self, weights: BidWeights, config: BidConfig, barrier: FatigueBarrier | None = None) -> None:
        self.weights, self.config = weights, config
        self.barrier = barrier  # a cost of each human bundle's predicted peak (the paper_barrier method's)
        self._key: tuple | None = None
        self._structure: _Structure | None = None
        # Per candidate_bundles input, its candidates: a new structure mostly regroups tasks seen before.
        self._candidates: dict[tuple, list[tuple[int, ...]]] = {}

    def build(
        self,
        now: float,
        tasks: Sequence[TaskView],
        bidders: Sequence[BidderView],
        human_stations: Sequence[str],
        pricing: Pricing,
    ) -> RoundInstance | None:
        """Price every (bidder, candidate bundle) pair at time ``now``; keep the positive bids that fit the
        bidder's capacity. None when nothing is biddable."""
        if not tasks or not bidders:
            return None
        key = (tuple(tasks), tuple(b[:4] for b in bidders), tuple(human_stations))  # all but capacity
        structure = self._structure
        if structure is None or key != self._key:
            if len(self._candidates) >= 4096:  # the tasks of an episode come and go
                self._candidates.clear()
            structure = self._structure = _structure(
                tasks, bidders, human_stations, self.weights, self.config, pricing, self._candidates
            )
            cacheable = all(b.start_station is not None for b in bidders)
            self._key = key if cacheable else None
        return self._price(now, tasks, bidders, pricing, structure)

    def _price(
        self,
        now: float,
        tasks: Sequence[TaskView],
        bidders: Sequence[BidderView],
        pricing: Pricing,
        structure: _Structure,
    ) -> RoundInstance | None:
        config, weights = self.config, self.weights
        values = config.task_values(now, structure.ready_t)
        # The bundles that keep a bid; their bids and durations:
        kept: list[_HumanBundle | _RobotBundle | _JointBundle] = []
        bids: list[PricedBid] = []
        durations: list[float] = []
        literal = config.model == "paper_literal"  # it prices the current fatigue only: no look-ahead to pay for
        peaks: list[float] = []  # the shield's, per human bid kept
        drawn = dict(structure.human_drawn)  # per task position a human may take, its drawn work seconds
        for b, bundles in structure.humans:
            bidder = bidders[b]
            index = bidder.index
            human_work = pricing.human_work
            work = {p: human_work(index, d) for p, d in drawn.items()}
            # The bundles that fit with their durations, and their look-ahead plans.
            fitting: list[tuple[_HumanBundle, float]] = []
            plans: list[list[PlannedTask]] = []
            for bundle in bundles:
                duration = 0.0
                for p, walk in zip(bundle.positions, bundle.walks, strict=True):
                    duration += walk + work[p]
                charged = _charged(duration, bidder.capacity_s, bidder.idle, len(bundle.positions) == 1)
                if charged is not None:  # a bundle that does not fit needs no look-ahead
                    fitting.append((bundle, charged))
                    if not literal:
                        plans.append(
                            [
                                (walk, loads, work[p])
                                for p, walk, loads in zip(bundle.positions, bundle.walks, bundle.loads, strict=True)
                            ]
                        )
            if not fitting:
                continue
            if literal:
                after = [[0.0] * len(bundle.positions) for bundle, _ in fitting]
            else:
                after = pricing.predict_fatigue(index, plans)
            f_now = pricing.fatigue_now(index)
            won: list[_HumanBundle] = []  # this human's bundles that keep a bid
            for (bundle, duration), predicted in zip(fitting, after, strict=True):
                bid = human_bid_valued(
                    _value(values, bundle.positions), bundle.complexity, f_now, predicted, weights, config, self.barrier
                )
                if bid.bid > 0 and math.isfinite(bid.bid):
                    kept.append(bundle)
                    won.append(bundle)
                    bids.append(bid)
                    durations.append(duration)
            if pricing.shield_peaks is not None and won:
                peaks += pricing.shield_peaks(
                    index,
                    [
                        [(walk, loads, drawn[p]) for p, walk, loads in zip(b.positions, b.walks, b.loads, strict=True)]
                        for b in won
                    ],
                )
        for b, robot_bundles in structure.robots:
            bidder = bidders[b]
            for robot_bundle in robot_bundles:
                charged = _charged(
                    robot_bundle.time_s, bidder.capacity_s, bidder.idle, len(robot_bundle.positions) == 1
                )
                if charged is not None:
                    bid = robot_bid_valued(_value(values, robot_bundle.positions), robot_bundle.costs, config)
                    if bid.bid > 0 and math.isfinite(bid.bid):
                        kept.append(robot_bundle)
                        bids.append(bid)
                        durations.append(charged)
                        if pricing.shield_peaks is not None:
                            peaks.append(math.nan)
        if structure.joints:
            self._price_joints(structure, tasks, bidders, pricing, values, drawn, kept, bids, durations, peaks)
        if not kept:
            return None
        key = tuple(map(id, kept))
        layout = structure.layouts.get(key)
        if layout is None:
            layout = structure.layouts[key] = _layout(kept)
        instance = _instance(len(tasks), [b.capacity_s for b in bidders], layout, bids, durations)
        # Fresh lists: a caller may keep or change a round's lists without touching the next round's.
        return RoundInstance(
            instance,
            list(structure.task_ids),
            list(layout.bid_agent),
            list(layout.bid_tasks),
            bids,
            durations,
            list(layout.bid_partner),
            peaks if pricing.shield_peaks is not None else None,
        )

    def _price_joints(
        self,
        structure: _Structure,
        tasks: Sequence[TaskView],
        bidders: Sequence[BidderView],
        pricing: Pricing,
        values: list[float],
        drawn: dict[int, float],
        kept: list,
        bids: list[PricedBid],
        durations: list[float],
        peaks: list[float],
    ) -> None:
        """Price the joint bundles (a human and a robot on one task) and append those that keep a bid. The bid
        uses both agents' capacity for the whole of it: the robot's travel, the human's walk, the joint work."""
        config, weights = self.config, self.weights
        by_index = {b.index: b for b in bidders}
        literal = config.model == "paper_literal"
        for b, bundles in structure.joints:
            human = bidders[b]
            index = human.index
            fitting: list[tuple[_JointBundle, float, float, float]] = []  # bundle, charged, duration, work
            plans: list[list[PlannedTask]] = []
            joint_work: dict[int, float] = {}  # per task: the human's joint work seconds (the same with any robot)
            for bundle in bundles:
                (p,) = bundle.positions
                robot = by_index[bundle.partner]
                work = joint_work.get(p)
                if work is None:
                    work = joint_work[p] = pricing.human_work(index, drawn[p]) * tasks[p].joint_time
                duration = bundle.travel_s + bundle.walk + work
                # (too long for both but taken alone: all the capacity the two share)
                shared = min(human.capacity_s, robot.capacity_s)
                charged = _charged(duration, shared, human.idle and robot.idle, True)
                if charged is None:
                    continue
                fitting.append((bundle, charged, duration, work))
                plans.append([(bundle.travel_s + bundle.walk, bundle.loads, work)])  # the human rests until it walks
            if not fitting:
                continue
            after = [[0.0]] * len(fitting) if literal else pricing.predict_fatigue(index, plans)
            f_now = pricing.fatigue_now(index)
            first = len(kept)
            for (bundle, charged, duration, work), predicted in zip(fitting, after, strict=True):
                energy = bundle.travel_j + bundle.standby_w * (bundle.walk + work)
                costs = robot_costs(duration, energy, (), weights, config)
                bid = joint_bid_valued(
                    values[bundle.positions[0]],
                    costs,
                    bundle.complexity,
                    f_now,
                    predicted,
                    weights,
                    config,
                    self.barrier,
                )
                if bid.bid > 0 and math.isfinite(bid.bid):
                    kept.append(bundle)
                    bids.append(bid)
                    durations.append(charged)
            if pricing.shield_peaks is not None and len(kept) > first:
                peaks += pricing.shield_peaks(
                    index,
                    [
                        [(bb.travel_s + bb.walk, bb.loads, drawn[bb.positions[0]] * tasks[bb.positions[0]].joint_time)]
                        for bb in kept[first:]
                    ],
                )


def _charged(duration: float, capacity: float, idle: bool, lone: bool) -> float | None:
    """The capacity a bundle of ``duration`` uses of bidders with ``capacity`` left (a joint bid's: the least of
    its two agents'), None if it does not fit: a ``lone`` task too long for ``idle`` bidders uses all of it."""
    if duration <= capacity + 1e-9:
        return duration
    if idle and lone:
        return capacity
    return None


def _structure(tasks, bidders, human_stations, weights, config, pricing, candidates) -> _Structure:
    if sorted(b.index for b in bidders) != list(range(len(bidders))):
        raise ValueError(f"bidder indices must be 0..{len(bidders) - 1}, got {[b.index for b in bidders]}")
    out = _Structure(
        [],
        [],
        [],
        [(p, t.human_s) for p, t in enumerate(tasks) if t.human_station],
        [t.id for t in tasks],
        [t.ready_t for t in tasks],
    )
    for kind in AgentKind:
        # Bundles share a station of the agent kind that would do them: the human's station for the
        # human, the robot's pose for the robot.
        eligible = [p for p, t in enumerate(tasks) if _station(t, kind)]
        if not eligible:
            continue
        stations = sorted({_station(tasks[p], kind) for p in eligible})
        groups = (
            tuple(stations.index(_station(tasks[p], kind)) for p in eligible),
            tuple(tasks[p].product for p in eligible),
            tuple(tasks[p].order for p in eligible),
        )
        combos = candidates.get(groups)
        if combos is None:
            combos = candidates[groups] = candidate_bundles(*groups, config.bundle_size, config.group_limit)
        combos = [tuple(eligible[i] for i in combo) for combo in combos]
        for b, bidder in enumerate(bidders):
            if bidder.kind != kind:
                continue
            if kind is AgentKind.HUMAN:
                out.humans.append((b, [_human(tasks, combo, bidder, pricing) for combo in combos]))
            else:
                priced = (_robot(tasks, combo, bidder, human_stations, weights, config, pricing) for combo in combos)
                out.robots.append((b, [r for r in priced if r is not None]))  # None: a station out of reach
    joint = [p for p, t in enumerate(tasks) if t.joint_loads is not None]
    if joint:
        robots = [r for r in bidders if r.kind is AgentKind.ROBOT]
        for b, bidder in enumerate(bidders):
            if bidder.kind is AgentKind.HUMAN:
                out.joints.append(
                    (
                        b,
                        [
                            j
                            for robot in robots
                            for p in joint
                            if (j := _joint(tasks[p], p, bidder, robot, pricing)) is not None
                        ],
                    )
                )
    return out


def _joint(task: TaskView, p: int, human: BidderView, robot: BidderView, pricing: Pricing) -> _JointBundle | None:
    pose = task.joint_station or task.robot_station
    travel = pricing.robot_plan(robot.slot, pose, 0.0, robot.start_station)
    if travel is None:  # out of this robot's reach
        return None
    # The robot's power at its pose: the energy of one more second there (the cell's plans are linear in it).
    standby = pricing.robot_plan(robot.slot, pose, 1.0, robot.start_station)
    assert standby is not None  # the same pose, reached just above
    standby_w = standby[1] - travel[1]
    walk = pricing.walk_time(human.slot, task.human_station, human.start_station)
    assert task.joint_loads is not None  # called for the joint tasks only
    return _JointBundle(
        human.index,
        robot.index,
        (p,),
        (task.id,),
        walk,
        travel[0],
        travel[1],
        standby_w,
        (task.complexity,),
        task.joint_loads,
    )


def _value(values: list[float], positions: tuple[int, ...]) -> float:
    # The bundle's summed task values, without a generator for the one-task bundles most rounds hold
    return values[positions[0]] if len(positions) == 1 else sum([values[p] for p in positions])


def _station(task: TaskView, kind: AgentKind) -> str:
    return task.human_station if kind is AgentKind.HUMAN else task.robot_station


def _robot(tasks, positions, bidder, human_stations, weights, config, pricing) -> _RobotBundle | None:
    bundle = [tasks[p] for p in positions]
    time_s = energy_j = 0.0
    at = bidder.start_station
    for t in bundle:
        plan = pricing.robot_plan(bidder.slot, t.robot_station, t.robot_work_s, at)
        if plan is None:
            return None
        time_s += plan[0]
        energy_j += plan[1]
        at = t.robot_station
    # The proximity term looks at the nearest human's current work.
    distances = [
        min((pricing.station_distance(t.robot_station, o) for o in human_stations), default=np.inf) for t in bundle
    ]
    return _RobotBundle(
        bidder.index,
        positions,
        tuple(t.id for t in bundle),
        time_s,
        robot_costs(time_s, energy_j, distances, weights, config),
    )


def _human(tasks, positions, bidder, pricing) -> _HumanBundle:
    bundle = [tasks[p] for p in positions]
    walks = []
    at = bidder.start_station
    for t in bundle:
        walks.append(pricing.walk_time(bidder.slot, t.human_station, at))
        at = t.human_station
    return _HumanBundle(
        bidder.index,
        positions,
        tuple(t.id for t in bundle),
        tuple(walks),
        tuple(t.complexity for t in bundle),
        tuple(t.loads for t in bundle),
    )


def _layout(kept: Sequence[_HumanBundle | _RobotBundle | _JointBundle]) -> _Layout:
    bid_agent = [bundle.agent for bundle in kept]
    ptr = list(accumulate((len(bundle.positions) for bundle in kept), initial=0))
    # One read-only buffer, the three arrays are views of it.
    ints = np.array(bid_agent + ptr + [p for bundle in kept for p in bundle.positions], dtype=np.int64)
    ints.flags.writeable = False
    m = len(kept)
    partner = [bundle.partner if isinstance(bundle, _JointBundle) else -1 for bundle in kept]
    agent_ptr = agents = None
    if any(q >= 0 for q in partner):  # the agents of each bid: its lead, then its partner
        agent_ptr = np.array(list(accumulate((1 + (q >= 0) for q in partner), initial=0)), dtype=np.int64)
        agents = np.array(
            [a for lead, q in zip(bid_agent, partner, strict=True) for a in ((lead, q) if q >= 0 else (lead,))],
            dtype=np.int64,
        )
        agent_ptr.flags.writeable = agents.flags.writeable = False
    return _Layout(
        bid_agent,
        [bundle.ids for bundle in kept],
        ints[:m],
        ints[m : 2 * m + 1],
        ints[2 * m + 1 :],
        partner,
        agent_ptr,
        agents,
    )


def _instance(
    n_tasks: int, capacities: list[float], layout: _Layout, bids: list[PricedBid], durations: list[float]
) -> WDPInstance:
    m, n = len(bids), len(capacities)
    # Bundles, agents and values are valid by construction; durations and capacities come from the twin's
    # measurements, so a bad one goes through the validating constructor, whose error names it.
    if not (all(c >= 0.0 for c in capacities) and all(0.0 <= d < math.inf for d in durations)):
        return WDPInstance(
            n_tasks,
            n,
            layout.agent,
            layout.ptr,
            layout.positions,
            [b.bid for b in bids],
            durations,
            capacities,
            [-1] * m,
            layout.agent_ptr,
            layout.agents,
        )
    # One read-only buffer for the float arrays too: the doubles packed into bytes, which numpy reads in place
    # (a third of the time of an array from a list and freezing it).
    pack = _PACK.get(2 * m + n)
    if pack is None:
        pack = _PACK[2 * m + n] = struct.Struct(f"{2 * m + n}d").pack
    floats = np.frombuffer(pack(*[b.bid for b in bids], *durations, *capacities), np.float64)
    return WDPInstance.trusted(
        n_tasks,
        n,
        layout.agent,
        layout.ptr,
        layout.positions,
        floats[:m],
        floats[m : 2 * m],
        floats[2 * m :],
        frozen=True,
        bid_agent_ptr=layout.agent_ptr,
        bid_agents=layout.agents,
    )


_PACK: dict[int, Callable[..., bytes]] = {}  # per number of doubles, its packer
