"""The allocation step: one round's pending tasks to the agents, by the episode's method.

An auction method prices the round (:mod:`.round_inputs`, ``allocators/round_builder.py``), runs its
allocator and the other greedies on the same instance, and has the oracle check it (every round, or every
``oracle.every``); ``exact`` allocates the oracle's optimum. A rule (``RULES``) queues the tasks from its own
time estimates. With the shield (:class:`~fatigue_auction.twin.admission.Admission`) only admissible bids, or
rule picks, are given, and what the method would have given a human without it is logged as a proposal.

The step reads the floor and returns an :class:`~fatigue_auction.twin.floor.Assignment` (every agent's new
queue, the joint tasks among them) with the round's number of bids; it writes the round, its winners' terms
and the proposals to the episode log.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from fatigue_auction.allocators import ALLOCATORS, Allocation, WDPInstance
from fatigue_auction.allocators.agents import JOINT, AgentKind
from fatigue_auction.allocators.baseline import baseline_assign
from fatigue_auction.allocators.bids import TERMS
from fatigue_auction.allocators.round_builder import PlannedTask, RoundBuilder, RoundInstance
from fatigue_auction.allocators.rules import fastest_assign, threshold_assign
from fatigue_auction.twin.floor import Assignment
from fatigue_auction.twin.methods import GREEDY, RULES, allocator_of

if TYPE_CHECKING:
    from fatigue_auction.allocators.plugged import Plugged
    from fatigue_auction.oracle import CvxpyOracle, HighsOracle
    from fatigue_auction.oracle.result import OracleResult
    from fatigue_auction.twin.admission import Admission
    from fatigue_auction.twin.episode_log import CycleTimer, EpisodeLog
    from fatigue_auction.twin.floor import Floor
    from fatigue_auction.twin.round_inputs import RoundInputs

    Oracle = HighsOracle | CvxpyOracle

NOTHING = Assignment({}, {})  # no agent has anything queued


@dataclass(frozen=True)
class OpenRound:
    """A priced round waiting for its decision (:meth:`AllocationStep.open_round`): the cycle and time, the
    round (with the shield: of its admissible bids), the whole round when the shield refused some bids (else
    None) and the cycle's timer."""

    cycle: int
    t: float
    rnd: RoundInstance
    unshielded: RoundInstance | None
    timer: CycleTimer


@dataclass(frozen=True)
class RoundResult:
    """What the last decided round gave: the round, the chosen allocation, the greedies' welfare by name and
    the oracle's check (None on a round it did not check)."""

    rnd: RoundInstance
    chosen: Allocation
    welfare: dict[str, float]
    checked: OracleResult | None


def make_oracle(kind: Literal["highs", "cvxpy", "off"], method: str, time_limit_s: float) -> Oracle | None:
    """The oracle that checks the rounds (``kind`` "off": none, unless the method is ``exact``, which allocates
    the oracle's optimum)."""
    if kind == "off" and method != "exact":
        return None
    from fatigue_auction.oracle import CvxpyOracle, EnumerationLimits, HighsOracle

    # Tied optima: the exact method allocates the oracle's winners, so HiGHS's MIP picks among them (the exact
    # method is "HiGHS as the allocator"); the other methods use only the optimum's value, the same for every
    # tied allocation, so the branch and bound's own choice is enough.
    ties = EnumerationLimits() if method == "exact" else EnumerationLimits(tie_tol=0.0)
    if kind == "cvxpy":
        return CvxpyOracle(time_limit=time_limit_s)
    return HighsOracle(time_limit=time_limit_s, enumeration=ties)


class AllocationStep:
    """The allocation of one episode's rounds by ``method`` (without the shield's suffix; ``label`` is the
    method's name as logged). :meth:`allocate` takes one round and returns what every agent works through
    next and the round's number of bids. ``plugged``: the method's allocator when it is a plugged one (each of
    its allocations checked, an infeasible one refused naming the round)."""

    def __init__(
        self,
        method: str,
        label: str,
        floor: Floor,
        inputs: RoundInputs,
        rounds: RoundBuilder,
        admission: Admission | None,
        oracle: Oracle | None,
        oracle_every: int,
        green_max: float,
        log: EpisodeLog,
        plugged: Plugged | None = None,
    ) -> None:
        self.method, self.label, self._plugged = method, label, plugged
        self.last: RoundResult | None = None  # the last decided round
        self._floor, self._inputs, self._rounds, self._admission = floor, inputs, rounds, admission
        self._oracle, self._oracle_every, self._green_max, self._log = oracle, oracle_every, green_max, log

    def allocate(
        self, cycle: int, t: float, fatigue: dict[int, float], pending: list[int], timer: CycleTimer
    ) -> tuple[Assignment, int]:
        """One round over the ``pending`` tasks at time ``t``: the agents' new queues, and the number of bids (0
        when nothing could be bid on, and for a rule). With the shield the round is the one of the admissible
        bids, and the method's choice without the shield is logged against it (the proposals table)."""
        opened = self.open_round(cycle, t, fatigue, pending, timer)
        return opened if not isinstance(opened, OpenRound) else self.close_round(opened)

    def open_round(
        self,
        cycle: int,
        t: float,
        fatigue: dict[int, float],
        pending: list[int],
        timer: CycleTimer,
        propose: bool = True,
    ) -> OpenRound | tuple[Assignment, int]:
        """The first half of :meth:`allocate`: the round priced (with the shield: its admissible bids), to be
        decided by :meth:`close_round`; or, when there is nothing to decide (a rule's round, no bid, every bid
        refused by the shield), what :meth:`allocate` returns. ``propose``: log the method's proposals of a
        round the shield refused whole (not for a policy's rounds, whose choice without the shield is unknown)."""
        inputs = self._inputs
        inputs.start_round(t, fatigue)
        if self.method in RULES:
            return self._rule(cycle, t, pending, fatigue), 0
        rnd = self._rounds.build(t, inputs.tasks(pending), inputs.bidders(t), inputs.human_stations(), inputs.pricing)
        timer.lap("bidding")
        if rnd is None:
            return NOTHING, 0
        rnd, unshielded = self._admitted(rnd)
        if unshielded is not None and rnd.instance.n_bids == 0:  # the shield refused every bid
            if propose:
                self._log_proposals(cycle, unshielded, self._choose(unshielded, cycle, t), rnd, None)
            timer.lap("bidding")
            return NOTHING, 0
        return OpenRound(cycle, t, rnd, unshielded, timer)

    def close_round(self, opened: OpenRound, policy: Allocation | None = None) -> tuple[Assignment, int]:
        """The second half of :meth:`allocate`: the round decided by the method (``policy`` None) or by a
        policy's feasible ``policy`` allocation (a Gymnasium agent's, ``fatigue_auction.gym``: the greedies
        still run as cross-checks and the oracle checks it as any method's; no proposals are logged, since what
        the policy would choose without the shield is not known). Returns the queues and the number of bids."""
        cycle, t, rnd, unshielded, timer = opened.cycle, opened.t, opened.rnd, opened.unshielded, opened.timer
        inst = rnd.instance
        method = allocator_of(self.method)  # (paper_barrier: paper's greedy, on its own bids)
        # The method's own allocator first (its latency is the one logged), then the other greedies.
        order = [method] + [g for g in GREEDY if g != method] if method in ALLOCATORS else list(GREEDY)
        greedy: dict[str, Allocation] = {}
        plugged, own = self._plugged, None
        t0 = time.perf_counter()
        if policy is not None:
            if not inst.is_feasible(policy.winners):
                raise ValueError(
                    f"the policy's allocation of round {self._log.n_rounds}: {inst.violations(policy.winners)}"
                )
            own = policy
        elif plugged is None:
            greedy[order[0]] = ALLOCATORS[order[0]](inst)
        else:  # checked: an infeasible allocation ends the episode, naming the round
            own = plugged.allocate(inst, self._where(cycle, t, inst))
        allocator_s = time.perf_counter() - t0 if policy is None else math.nan  # (a policy's time is its own)
        timer.lap("allocator")
        for name in order if own is not None else order[1:]:
            greedy[name] = ALLOCATORS[name](inst)
        timer.lap("allocator_crosscheck")
        incumbent = max(greedy.values(), key=lambda a: a.welfare).winners
        checked, lp = None, math.nan
        oracle = self._oracle  # (the exact method's is never None)
        if oracle is not None and (method == "exact" or self._log.n_rounds % self._oracle_every == 0):
            checked, lp = oracle.check(inst, incumbent)
            timer.lap("oracle")
        if method == "exact" and checked is not None and policy is None:
            # The exact method allocates the oracle's optimum; its latency is the whole exact check.
            chosen = Allocation(np.asarray(checked.winners, dtype=np.int64), float(checked.objective))
            allocator_s = checked.ms / 1e3
        else:
            chosen = own if own is not None else greedy[method]
        welfare = {name: a.welfare for name, a in greedy.items()}
        assignment = self._queue_winners(rnd, chosen)
        timer.lap("bidding")
        if self._admission is not None and policy is None:
            proposed = chosen if unshielded is None else self._choose(unshielded, cycle, t)
            self._log_proposals(cycle, unshielded or rnd, proposed, rnd, chosen)
        self._log.round(
            cycle, inst, rnd.task_ids, self.label, chosen, allocator_s, welfare, checked, lp, rnd.bid_partner
        )
        self._log.decisions(cycle, rnd, chosen, [a.id for a in self._floor.agents], TERMS)
        timer.lap("logging")
        self.last = RoundResult(rnd, chosen, welfare, checked)
        return assignment, inst.n_bids

    def _admitted(self, rnd: RoundInstance) -> tuple[RoundInstance, RoundInstance | None]:
        """The round of the bids the shield admits, and the whole round if it refuses any (else None)."""
        if self._admission is None or rnd.peaks is None:
            return rnd, None
        admissible = [self._admission.admits(p) for p in rnd.peaks]  # (NaN: a robot's bid)
        return (rnd, None) if all(admissible) else (rnd.subset(admissible), rnd)

    def _where(self, cycle: int, t: float, inst: WDPInstance, what: str = "round") -> str:
        """Where a plugged allocator was asked: the round's number in the rounds table, its cycle and time."""
        return (
            f"{what} {self._log.n_rounds} of the episode (cycle {cycle}, t = {t:.1f} s; {inst.n_tasks} tasks, "
            f"{inst.n_bids} bids)"
        )

    def _choose(self, rnd: RoundInstance, cycle: int, t: float) -> Allocation:
        """The method's allocation of a round (the exact method's: the oracle's optimum)."""
        if self._plugged is not None:
            return self._plugged.allocate(rnd.instance, self._where(cycle, t, rnd.instance, "the unshielded round"))
        if self.method == "exact" and self._oracle is not None:
            incumbent = ALLOCATORS["local_search"](rnd.instance).winners
            checked, _ = self._oracle.check(rnd.instance, incumbent)
            return Allocation(np.asarray(checked.winners, dtype=np.int64), float(checked.objective))
        return ALLOCATORS[allocator_of(self.method)](rnd.instance)

    def _log_proposals(
        self, cycle: int, full: RoundInstance, proposed: Allocation, shielded: RoundInstance, chosen: Allocation | None
    ) -> None:
        """Log each human bid the method would win without the shield (a proposal), with its peak and whether
        the shielded allocation gives that human that bundle (if not: an intervention)."""

        def key(rnd: RoundInstance, j: int) -> tuple:  # who gets which tasks (a joint bid: its human and robot)
            return rnd.bid_agent[j], rnd.bid_partner[j], rnd.bid_tasks[j]

        admission, peaks, agents = self._admission, full.peaks, self._floor.agents
        if admission is None or peaks is None:  # no shield, no proposals
            return
        won = set() if chosen is None else {key(shielded, j) for j in chosen.winners.tolist()}
        for j in sorted(proposed.winners.tolist()):
            a, partner = agents[full.bid_agent[j]], full.bid_partner[j]
            if a.kind is AgentKind.HUMAN:
                who = a.id if partner < 0 else f"{a.id}+{agents[partner].id}"
                self._log.proposal(
                    cycle, who, full.bid_tasks[j], peaks[j], admission.admits(peaks[j]), key(full, j) not in won
                )

    def _queue_winners(self, rnd: RoundInstance, chosen: Allocation) -> Assignment:
        # An agent works through its winning bundles in stage order, each bundle in its own order.
        tasks = self._floor.workflow.tasks
        winners = chosen.winners.tolist()
        winners.sort(key=lambda j: (tasks[rnd.bid_tasks[j][0]].stage, rnd.bid_tasks[j][0]))
        queues: dict[int, list[int]] = {}
        joint: dict[int, tuple[int, int]] = {}
        for j in winners:
            queues.setdefault(rnd.bid_agent[j], []).extend(rnd.bid_tasks[j])
            if rnd.bid_partner[j] >= 0:  # a joint bid: one task, in both agents' queues
                queues.setdefault(rnd.bid_partner[j], []).extend(rnd.bid_tasks[j])
                joint[rnd.bid_tasks[j][0]] = (rnd.bid_agent[j], rnd.bid_partner[j])
        return Assignment(queues, joint)

    def _rule(self, cycle: int, t: float, pending: list[int], fatigue: dict[int, float]) -> Assignment:
        """Queue the ``pending`` tasks by the method's rule (``RULES``), from the rules' own time estimates. The
        options are the agents and, for tasks that may be done jointly, every pair of a human and a robot. With
        the shield a human may not be given a task whose peak fatigue passes the limit; each task the rule would
        give a human (alone or with a robot) without the shield is logged as a proposal."""
        floor, inputs = self._floor, self._inputs
        agents, pricing, work_s = floor.agents, inputs.pricing, floor.work_s
        views = inputs.tasks(pending)
        kinds = [0 if a.kind is AgentKind.HUMAN else 1 for a in agents]
        code = {AgentKind.HUMAN: 0, AgentKind.ROBOT: 1, JOINT: 2}
        types, tasks = floor.workflow.config.tasks, floor.workflow.tasks
        rule = [code[types[tasks[v.id].type].baseline] for v in views]
        humans = [a for a in agents if a.kind is AgentKind.HUMAN]
        robots = [a for a in agents if a.kind is AgentKind.ROBOT]
        # A pair is an option when both of its agents are free: a human held for a robot that is busy elsewhere
        # would idle meanwhile.
        free = [a for a in agents if a.current is None and not floor.resting(a)]
        pairs = (
            [(h.index, r.index) for h in humans if h in free for r in robots if r in free]
            if any(v.joint_loads is not None for v in views)
            else []
        )
        # A task an option cannot do (or reach) takes forever for it, so the rule never queues it there. Per
        # (option, task) a human takes part in: its plan for the shield (rest or walk s, loads, drawn work s).
        durations = [[math.inf] * len(views) for _ in range(len(agents) + len(pairs))]
        plans: dict[tuple[int, int], tuple[int, PlannedTask]] = {}
        for a in agents:
            for j, v in enumerate(views):
                if a.kind is AgentKind.HUMAN and v.human_station:
                    # The rule's own estimate, blind to fatigue like the rule itself.
                    walk = pricing.walk_time(a.slot, v.human_station, a.station)
                    durations[a.index][j] = walk + work_s(a, v.human_s, 0.0)
                    plans[a.index, j] = (a.index, (walk, v.loads, v.human_s))
                elif a.kind is AgentKind.ROBOT and v.robot_station:
                    plan = pricing.robot_plan(a.slot, v.robot_station, v.robot_work_s, a.station)
                    if plan is not None:  # None: out of this robot's reach
                        durations[a.index][j] = plan[0]
        for q, (hi, ri) in enumerate(pairs):  # together: the robot travels, the human walks, both work
            h, r, o = agents[hi], agents[ri], len(agents) + q
            for j, v in enumerate(views):
                if v.joint_loads is None:
                    continue
                travel = pricing.robot_plan(r.slot, v.joint_station or v.robot_station, 0.0, r.station)
                if travel is not None:
                    walk = pricing.walk_time(h.slot, v.human_station, h.station)
                    drawn = v.human_s * v.joint_time
                    durations[o][j] = travel[0] + walk + work_s(h, drawn, 0.0)
                    plans[o, j] = (hi, (travel[0] + walk, v.joint_loads, drawn))
        bidders = inputs.bidders(t)
        order, capacity, idle = [v.order for v in views], [b.capacity_s for b in bidders], [b.idle for b in bidders]

        def assign(durations: list[list[float]]) -> tuple[dict[int, list[int]], dict[int, int]]:
            """The queues, and per task position the option it went to."""
            method = self.method
            joint: dict[int, tuple[int, int]] = {}  # per task position given to a pair: the pair
            if method == "baseline":
                queues = baseline_assign(rule, order, durations, kinds, capacity, idle, pairs, joint)
            elif method == "fastest":
                queues = fastest_assign(order, durations, capacity, idle, pairs, joint)
            else:  # threshold: a human below the orange band, else a robot
                rested = [a.kind is AgentKind.HUMAN and fatigue[a.index] <= self._green_max for a in agents]
                queues = threshold_assign(order, durations, kinds, capacity, rested, idle)
            owner = {p: a for a, positions in queues.items() for p in positions if p not in joint}
            owner.update({p: len(agents) + pairs.index(pair) for p, pair in joint.items()})
            return queues, owner

        queues, owner = assign(durations)
        proposed_owner = owner  # what the rule gives without the shield
        admission = self._admission
        if admission is not None:
            # Only the human options the rule picks are looked ahead: one refused, the rule runs again without it,
            # until every pick is admissible. The rule takes each task's best option among those left, so this
            # gives what refusing every inadmissible option at once gives, at a fraction of the look-aheads.
            peaks: dict[tuple[int, int], float] = {}
            refused: set[tuple[int, int]] = set()
            while True:
                picked = sorted((o, p) for p, o in owner.items() if (o, p) in plans and (o, p) not in peaks)
                for index in sorted({plans[key][0] for key in picked}):
                    keys = [key for key in picked if plans[key][0] == index]
                    peaks.update(zip(keys, admission.peaks(index, t, [[plans[key][1]] for key in keys]), strict=True))
                new = {key for key in picked if not admission.admits(peaks[key])}
                if not new:
                    break
                refused |= new
                queues, owner = assign(
                    [
                        [math.inf if (o, j) in refused else d for j, d in enumerate(row)]
                        for o, row in enumerate(durations)
                    ]
                )
            for p, o in sorted(proposed_owner.items()):
                if (o, p) in plans:  # a human's proposal, alone or with a robot
                    who = agents[o].id if o < len(agents) else "+".join(agents[i].id for i in pairs[o - len(agents)])
                    self._log.proposal(
                        cycle, who, (views[p].id,), peaks[o, p], (o, p) not in refused, owner.get(p) != o
                    )
        return Assignment(
            {index: [views[p].id for p in positions] for index, positions in queues.items()},
            {views[p].id: pairs[o - len(agents)] for p, o in owner.items() if o >= len(agents)},
        )
