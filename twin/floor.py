"""The floor: who is where doing what, and what may start.

Every agent's work state (:class:`AgentState`: its queue, its running task, where it works), the joint
tasks a human and a robot do together (:class:`JointRun`), and the floor's rules:

- an idle agent starts the first task of its queue that the station interlock (:mod:`.interlock`) allows; a
  joint task starts when both of its agents are free and have it queued (its robot travels first, then its
  human walks in and both work);
- idle agents clear the way: an idle robot in a waiting human's way goes home, an idle human with nothing
  queued in a waiting robot's way steps aside, and an idle human for whom the separation monitor has held a
  travelling robot still for ``agents.step_aside_after_s`` walks away from its tool;
- tasks the cell reports done are finished in the workflow; every human's FMU load follows its activity;
- task conservation: every released task is waiting, ready, running or done, a running task has one agent
  (two for a joint task).

The floor knows nothing of the auction: it is told what each agent should work through next
(:meth:`Floor.assign`, an :class:`Assignment`) and answers with commands for the cell, loads for the FMUs and
the tasks finished. The fatigue it needs (a human's work time depends on it) is handed in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, NamedTuple

from fatigue_auction.allocators.agents import JOINT, AgentKind, agent_id
from fatigue_auction.twin.cell import CellObservation, HumanCommand, PflPair, RobotCommand
from fatigue_auction.twin.interlock import StationInterlock
from fatigue_auction.twin.layout import HOME
from fatigue_auction.twin.workflow import State, Task, Workflow

if TYPE_CHECKING:
    from fatigue_auction.twin.cell import Cell
    from fatigue_auction.twin.episode_config import AgentsConfig


@dataclass
class JointRun:
    """A task a human and a robot do together: the robot travels to its pose first ("travel"); when it is there
    ("ready") the human walks to its station while the robot waits, then both work ("work"); the task is done
    when both are. In the work phase the robot is in power and force limiting with its human, its speed capped
    at ``v_max``; before it (the robot on its way) speed and separation monitoring covers the human too."""

    human: int  # agent indices
    robot: int
    station: str  # where the human works
    pose: str  # where the robot works
    phase: Literal["travel", "ready", "work"] = "travel"
    done: set[int] = field(default_factory=set)
    v_max: float = math.inf  # m/s, the PFL cap of the work phase (the cell's, for this robot and station)


@dataclass
class AgentState:
    id: str
    kind: AgentKind
    index: int  # position among all agents (the instance's agent index)
    slot: int  # index among the agents of its kind (the cell's robot / human index)
    queue: list[int] = field(default_factory=list)
    current: int | None = None  # running task id
    station: str | None = None  # where the current or last task is done (None: where it started)
    came_from: str | None = None  # where the running task's travel started
    started_t: float = 0.0
    expected_s: float = 0.0  # planned duration of the running task, for the commitment horizon

    def remaining(self, t: float) -> float:
        return max(0.0, self.started_t + self.expected_s - t) if self.current is not None else 0.0


def agents_of(humans: int, robots: int) -> list[AgentState]:
    """The agents of a cell of ``humans`` humans and ``robots`` robots: the humans first, each kind by slot."""
    agents: list[AgentState] = []
    for kind, count in ((AgentKind.HUMAN, humans), (AgentKind.ROBOT, robots)):
        for slot in range(count):
            agents.append(AgentState(agent_id(kind, slot), kind, len(agents), slot))
    return agents


@dataclass(frozen=True)
class Assignment:
    """What every agent works through next: per agent index, its tasks in order (an agent not named: none),
    and the tasks among them done jointly, each with its (human, robot) agent indices (the task is in both
    queues)."""

    queues: Mapping[int, Sequence[int]]
    joint: Mapping[int, tuple[int, int]]


class Finished(NamedTuple):
    """A task finished in a step, with who did it: an agent's id and kind, or ``human<k>+robot<j>`` and
    ``JOINT`` for a joint task."""

    task: Task
    agent_id: str
    kind: AgentKind | str


class Floor:
    """The agents of one episode at work in its cell and its workflow.

    ``obs`` is the cell's last observation (:meth:`observe`); ``on_break`` per human whether it is on a
    break this cycle (a human on a break starts nothing and bids on nothing).
    """

    def __init__(
        self,
        agents: list[AgentState],
        config: AgentsConfig,
        skill: int,
        time_factors: Sequence[float],
        workflow: Workflow,
        cell: Cell,
        obs: CellObservation,
    ) -> None:
        self.agents, self.config, self.workflow, self.cell, self.obs = agents, config, workflow, cell, obs
        self._skill, self._time_factor = skill, list(time_factors)
        self.interlock = StationInterlock(cell, config.station_interlock_m)
        self.on_break = [False] * config.humans
        self.joint_queued: dict[int, tuple[int, int]] = {}  # task -> (human, robot) of its queued joint work
        self.joint: dict[int, JointRun] = {}  # the joint tasks started, by task id
        self._held_since: dict[int, float] = {}  # per robot slot: since when the monitor holds it still en route
        self._loads_of: dict[int, int | None] = {}  # per human: the task whose loads its FMUs have (None: rest)
        self._checked_revision = -1  # the workflow revision the conservation check last saw

    # ------------------------------------------------------------------ what the floor is told and shown
    def observe(self, obs: CellObservation) -> None:
        """The cell's observation after a step (or a still span)."""
        self.obs = obs

    def assign(self, assignment: Assignment) -> None:
        """Replace every agent's queue (a task not yet started may move to another agent)."""
        for a in self.agents:
            a.queue = list(assignment.queues.get(a.index, ()))
        self.joint_queued = dict(assignment.joint)

    # ------------------------------------------------------------------ what an agent is and does
    def resting(self, agent: AgentState) -> bool:
        """A human on a break."""
        return agent.kind is AgentKind.HUMAN and self.on_break[agent.slot]

    def work_s(self, human: AgentState, drawn_s: float, fatigue: float) -> float:
        """A human's work time for a task drawn at ``drawn_s``: slower when tired, faster when skilled, times
        its own time factor."""
        return self.workflow.config.human_duration(drawn_s, fatigue, self._skill) * self._time_factor[human.slot]

    def task_loads(self, task_id: int) -> dict[str, float]:
        """The loads a running task puts on its human (lighter when done jointly)."""
        task = self.workflow.tasks[task_id]
        loads = self.workflow.config.tasks[task.type].loads_at(task.complexity)
        return self.workflow.config.joint_loads(loads) if task_id in self.joint else loads

    def station_of(self, task_id: int, kind: AgentKind) -> str:
        return self.workflow.config.tasks[self.workflow.tasks[task_id].type].station(kind)

    def joint_station_of(self, task_id: int, kind: AgentKind) -> str:
        """Where ``kind`` does ``task_id`` jointly: the human at its station, the robot at that station's hand-over
        point (the layout's shared workspace)."""
        station = self.station_of(task_id, AgentKind.HUMAN)
        return station if kind is AgentKind.HUMAN else self.cell.layout.handover(station)

    def pfl_pairs(self) -> dict[int, PflPair]:
        """Per robot (its number in the cell) in the work phase of a joint task: its partner and its speed cap,
        for the cell's power and force limiting."""
        return {
            self.agents[run.robot].slot: PflPair(self.agents[run.human].slot, run.v_max)
            for run in self.joint.values()
            if run.phase == "work"
        }

    def place(self, agent: AgentState) -> str | None:
        """Where an agent is: its last station, or where a human starts before its first task."""
        if agent.station is None and agent.kind is AgentKind.HUMAN:
            return self.cell.layout.human_starts[agent.slot]
        return agent.station

    # ------------------------------------------------------------------ act
    def dispatch(
        self, t: float, fatigue: Mapping[int, float]
    ) -> tuple[dict[int, RobotCommand], dict[int, HumanCommand]]:
        """Idle agents start the first task of their queue that the station interlock allows; returns the new
        commands per robot and per human (by their number in the cell)."""
        robots: dict[int, RobotCommand] = {}
        humans: dict[int, HumanCommand] = {}
        self._work_together(fatigue, robots, humans)
        waiting: dict[AgentKind, list[str]] = {AgentKind.HUMAN: [], AgentKind.ROBOT: []}  # stations waited for
        for a in self.agents:
            if a.current is not None or not a.queue or self.resting(a) or self._parking(a):
                continue
            free = next(((k, st) for k, i in enumerate(a.queue) if (st := self._startable(a, i)) is not None), None)
            if free is None:
                head = a.queue[0]
                joint = head in self.joint_queued
                waiting[a.kind].append(self.joint_station_of(head, a.kind) if joint else self.station_of(head, a.kind))
                continue
            k, station = free
            if a.queue[k] in self.joint_queued:
                self._start_joint(a.queue[k], t, fatigue, robots)
                continue
            task = self.workflow.start(a.queue.pop(k), a.id, t)
            if a.kind is AgentKind.ROBOT:
                a.expected_s = self.cell.plan_robot_task(station, task.robot_s, a.station, robot=a.slot).duration_s
                robots[a.slot] = RobotCommand(station, task.robot_s)
            else:
                work = self.work_s(a, task.human_s, fatigue[a.index])
                a.expected_s = self.cell.plan_human_path(station, a.station, human=a.slot) + work
                humans[a.slot] = HumanCommand(station, work)
            a.current, a.came_from, a.station, a.started_t = task.id, a.station, station, t
        for station in waiting[AgentKind.HUMAN]:  # robots and idle humans left in a human's way clear it
            robots.update(self._park_robots(station))
            for slot, command in self._make_room(station).items():
                humans.setdefault(slot, command)
        for station in waiting[AgentKind.ROBOT]:  # and idle humans in a robot's way step aside
            humans.update(self._step_aside(station))
        for slot, command in self._clear_held_robots(t).items():
            humans.setdefault(slot, command)
        return robots, humans

    def _startable(self, a: AgentState, task_id: int) -> str | None:
        """Where ``a`` would do ``task_id`` if it may start it now (the station interlock allows it; for a joint
        task, its partner is idle, not on a break, and has it queued too), else None."""
        station = self.station_of(task_id, a.kind)
        pair = self.joint_queued.get(task_id)
        if pair is None:
            return None if self._blocked(a, station) else station
        partner = self.agents[pair[1] if a.kind is AgentKind.HUMAN else pair[0]]
        if partner.current is not None or self.resting(partner) or task_id not in partner.queue:
            return None
        station = self.joint_station_of(task_id, a.kind)
        if self._blocked(a, station, partner) or self._blocked(
            partner, self.joint_station_of(task_id, partner.kind), a
        ):
            return None
        return station

    def _start_joint(
        self, task_id: int, t: float, fatigue: Mapping[int, float], robots: dict[int, RobotCommand]
    ) -> None:
        """Start a joint task: its robot travels to its pose (its human follows when the robot is there)."""
        h, r = (self.agents[i] for i in self.joint_queued[task_id])
        task = self.workflow.start(task_id, f"{h.id}+{r.id}", t)
        pose, station = self.joint_station_of(task_id, AgentKind.ROBOT), self.joint_station_of(task_id, AgentKind.HUMAN)
        travel = self.cell.plan_robot_task(pose, 0.0, r.station, robot=r.slot).duration_s
        walk = self.cell.plan_human_path(station, h.station, human=h.slot)
        work = self.work_s(h, task.human_s, fatigue[h.index]) * self.workflow.config.joint_time_factor
        for a, where in ((h, station), (r, pose)):
            a.queue.remove(task_id)
            a.expected_s = travel + walk + work
            a.current, a.came_from, a.station, a.started_t = task_id, a.station, where, t
        robots[r.slot] = RobotCommand(pose, 0.0)
        self.joint[task_id] = JointRun(h.index, r.index, station, pose)

    def _work_together(
        self, fatigue: Mapping[int, float], robots: dict[int, RobotCommand], humans: dict[int, HumanCommand]
    ) -> None:
        """The joint tasks whose robot has reached its pose: the human walks to its station and works, the robot
        waits and works there until the human is done."""
        for task_id, run in self.joint.items():
            if run.phase != "ready":
                continue
            h, r, task = self.agents[run.human], self.agents[run.robot], self.workflow.tasks[task_id]
            work = self.work_s(h, task.human_s, fatigue[h.index]) * self.workflow.config.joint_time_factor
            walk = self.cell.plan_human_path(run.station, human=h.slot)
            humans[h.slot] = HumanCommand(run.station, work)
            robots[r.slot] = RobotCommand(run.pose, walk + work)
            run.phase, run.v_max = "work", self.cell.pfl_limit(run.station)[0]

    # ------------------------------------------------------------------ the interlock and clearing the way
    def _parking(self, a: AgentState) -> bool:
        """A robot without a task whose arm is still on its way (sent home): it takes no task until it is there,
        or its task would be planned from where it is not."""
        return a.kind is AgentKind.ROBOT and a.current is None and self.cell.robot_states[a.slot].travelling

    def _occupied(self, o: AgentState) -> tuple[str | None, ...]:
        # Where an agent works, is bound for or last worked is occupied (an idle agent stays where it finished);
        # a robot running a task also occupies where its travel began. And where it physically is, read from
        # the cell: a robot's arm at its pose or anywhere along the move it is on (the separation monitor may
        # hold it there: a robot sent home is not home until it has arrived), a human at the station it stands at.
        commanded = (o.station, o.came_from) if o.current is not None else (self.place(o),)
        if o.kind is AgentKind.ROBOT:
            return (*commanded, *self.cell.robot_places(o.slot))
        return (*commanded, self.cell.human_place(o.slot))

    def _humans_at(self, station: str, but: AgentState | None = None) -> bool:
        """Whether a human other than ``but`` works, stands at or is bound for ``station`` (a station holds one
        human at a time: the cell does not monitor human-human contact)."""
        return any(station in self._occupied(o) for o in self.agents if o.kind is AgentKind.HUMAN and o is not but)

    def _blocked(self, agent: AgentState, station: str, partner: AgentState | None = None) -> bool:
        """Whether the station interlock keeps ``agent`` from starting work at ``station`` (its joint task's
        ``partner`` left out: the two work side by side by design)."""
        conflict, others = self.interlock.conflict, [a for a in self.agents if a is not agent and a is not partner]
        if agent.kind is AgentKind.ROBOT:
            return any(
                conflict(station, self.place(o))
                if o.kind is AgentKind.HUMAN
                else any(self.interlock.robots_clash(station, place) for place in self._occupied(o))
                for o in others
            )
        if any(conflict(place, station) for o in others if o.kind is AgentKind.ROBOT for place in self._occupied(o)):
            return True
        return self._humans_at(station, agent)

    def _park_robots(self, human_station: str) -> dict[int, RobotCommand]:
        """Send idle robots that stand in the human's way to their home pose."""
        commands: dict[int, RobotCommand] = {}
        for r in self.agents:
            if r.kind is AgentKind.ROBOT and r.current is None and self.interlock.conflict(r.station, human_station):
                commands[r.slot] = RobotCommand(HOME, 0.0)
                r.station = HOME
        return commands

    def _step_aside(self, robot_station: str) -> dict[int, HumanCommand]:
        """Send idle humans with nothing queued that stand in a robot's way to the nearest human station clear
        of every robot's work and of the other humans (without this, a robot whose queue the idle human blocks
        would wait for good)."""
        conflict = self.interlock.conflict
        commands: dict[int, HumanCommand] = {}
        robot_places = {
            robot_station,
            *(p for r in self.agents if r.kind is AgentKind.ROBOT for p in self._occupied(r)),
        }
        for h in self.agents:
            if (
                h.kind is not AgentKind.HUMAN
                or h.current is not None
                or h.queue
                or not conflict(robot_station, self.place(h))
            ):
                continue
            self._send_to_clear(h, robot_places, commands)
        return commands

    def _make_room(self, human_station: str) -> dict[int, HumanCommand]:
        """Send idle humans that stand at a station another human waits for to the nearest human station clear
        of every robot's work and of the other humans (one human per station: without this, two idle humans who
        each wait for the other's station would wait for good)."""
        commands: dict[int, HumanCommand] = {}
        robot_places = {p for r in self.agents if r.kind is AgentKind.ROBOT for p in self._occupied(r)}
        for h in self.agents:
            if h.kind is not AgentKind.HUMAN or h.current is not None or human_station not in self._occupied(h):
                continue
            if not any(
                o.kind is AgentKind.HUMAN
                and o is not h
                and o.current is None
                and o.queue
                and self.station_of(o.queue[0], o.kind) == human_station
                for o in self.agents
            ):
                continue
            self._send_to_clear(h, robot_places, commands, avoid=human_station)
        return commands

    def _send_to_clear(
        self, h: AgentState, robot_places: set[str | None], commands: dict[int, HumanCommand], avoid: str | None = None
    ) -> None:
        """Send idle human ``h`` to the nearest human station (not ``avoid``) clear of ``robot_places`` and of
        the other humans, if there is one."""
        conflict = self.interlock.conflict
        clear = [
            s
            for s in self.cell.layout.stations
            if s != avoid and not self._humans_at(s, h) and not any(conflict(p, s) for p in robot_places)
        ]
        if clear:
            target = min(clear, key=lambda s: (self.cell.plan_human_path(s, self.place(h), human=h.slot), s))
            commands[h.slot] = HumanCommand(target, 0.0, reach=False)
            h.station = target

    def _clear_held_robots(self, t: float) -> dict[int, HumanCommand]:
        """Send an idle human for whom the separation monitor has held a travelling robot still (the robot's
        closest human, speed scale 0 up to rounding) for ``agents.step_aside_after_s`` to the nearest human
        station farther from the robot's tool, clear of the robots' work and of the other humans. The interlock
        keeps work apart at the stations, not along a robot's way between them: without this an idle human
        standing near that way would hold the robot, and the work queued behind it, for good."""
        commands: dict[int, HumanCommand] = {}
        layout = self.cell.layout
        for r in self.agents:
            if r.kind is not AgentKind.ROBOT:
                continue
            status = self.obs.robots[r.slot]
            # (a robot on its way home counts: it holds the work that waits for its pose to clear)
            if status.speed_scale > 1e-9 or not self.cell.robot_states[r.slot].travelling:
                self._held_since.pop(r.slot, None)
                continue
            since = self._held_since.setdefault(r.slot, t)
            h = next(a for a in self.agents if a.kind is AgentKind.HUMAN and a.slot == status.closest_human)
            # A human waiting for its joint task's robot to reach its pose is as idle as any: it may be in the way.
            waits = h.current in self.joint and self.joint[h.current].phase == "travel"
            if t - since < self.config.step_aside_after_s or not (h.current is None or waits) or h.slot in commands:
                continue
            here = (self.obs.humans[h.slot].station or h.came_from) if waits else self.place(h)
            assert here is not None  # a human stands at a station, or comes from one
            reach = math.dist(layout.station(here).reach, status.tool)
            robot_places = {p for o in self.agents if o.kind is AgentKind.ROBOT for p in self._occupied(o)}
            away = [
                s
                for s in layout.stations
                if not self._humans_at(s, h)
                and math.dist(layout.station(s).reach, status.tool) > reach
                and not any(self.interlock.conflict(p, s) for p in robot_places)
            ]
            if away:
                target = min(away, key=lambda s: (self.cell.plan_human_path(s, here, human=h.slot), s))
                commands[h.slot] = HumanCommand(target, 0.0, reach=False)
                if not waits:  # (a waiting human's station stays its joint task's)
                    h.station = target
        return commands

    # ------------------------------------------------------------------ loads, completions, conservation
    def load_changes(self) -> dict[int, dict[str, float]]:
        """Per human (agent index) whose FMU load changes: its new loads, the task's while the cell reported it
        working, else rest (no loads). A human whose load is as in the last cycle is left out: setting the
        same loads again would change nothing."""
        changes: dict[int, dict[str, float]] = {}
        for a in self.agents:
            if a.kind is not AgentKind.HUMAN:
                continue
            task_id = a.current if a.current is not None and self.obs.humans[a.slot].working else None
            if a.index in self._loads_of and self._loads_of[a.index] == task_id:
                continue
            self._loads_of[a.index] = task_id
            changes[a.index] = self.task_loads(task_id) if task_id is not None else {}
        return changes

    def complete(self, t: float) -> tuple[bool, list[Finished]]:
        """Finish the tasks the last observation reports done; whether an agent freed up, and the tasks
        finished."""
        freed, finished = False, []
        obs = self.obs
        for a in self.agents:
            status = obs.robots[a.slot] if a.kind is AgentKind.ROBOT else obs.humans[a.slot]
            if not (status.done and a.current is not None):
                continue
            run = self.joint.get(a.current)
            if run is None:
                self.workflow.finish(a.current, t)
                finished.append(Finished(self.workflow.tasks[a.current], a.id, a.kind))
                a.current = None
                freed = True
            elif run.phase == "travel" and a.kind is AgentKind.ROBOT:  # the robot is at its pose
                run.phase = "ready"
                freed = True  # (the next cycle starts the joint work)
            elif run.phase == "work":
                run.done.add(a.index)
                if len(run.done) == 2:
                    h, r = self.agents[run.human], self.agents[run.robot]
                    task_id = a.current
                    self.workflow.finish(task_id, t)
                    finished.append(Finished(self.workflow.tasks[task_id], f"{h.id}+{r.id}", JOINT))
                    del self.joint[task_id]
                    h.current = r.current = None
                    freed = True
        return freed, finished

    def check_conservation(self, cycle: int) -> None:
        """Every released task is waiting, ready, running or done; a running task has exactly one agent.
        Checked after every cycle that changed a task's state (the workflow's revision moved): tasks change
        state only through the workflow, and agents take and drop tasks only with it."""
        if self.workflow.revision == self._checked_revision:
            return
        self._checked_revision = self.workflow.revision
        running = [a.current for a in self.agents if a.current is not None]
        counts = self.workflow.counts()
        # One agent per running task, two (its human and its robot) for a joint one.
        agents_ok = all(running.count(i) == (2 if i in self.joint else 1) for i in set(running))
        if counts[State.RUNNING] != len(set(running)) or not agents_ok or not set(self.joint) <= set(running):
            raise RuntimeError(f"cycle {cycle}: task conservation broken ({counts}, running {running})")
