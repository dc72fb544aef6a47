"""The slim cell: it composes the simulator, the agents, the scene and the separation monitoring.

Timing model of one step ``h``:
- each robot's speed scale is decided at the start of the step from its separations measured at the end of
  the last one (the monitor reacts one cycle late: T_r >= h), and holds for the whole step. Every human
  imposes its own limit (its distance, its semaphore) and the robot obeys the strictest: with one semaphore
  colour that is the closest human's, and a tired human a little further away still counts;
- a robot's trajectory advances by ``scale * h`` (throttling costs real time); its dwell at the station
  (the operation itself, tool held at the station pose) runs at full rate;
- a human walks at constant speed, then works for the dwell (right hand on the work point);
- every agent is swept through ``substeps`` instants inside the step, and every robot-human pair is
  checked at each of them (:mod:`~fatigue_auction.twin.cell.separation`).

Robot-robot and human-human contacts are not monitored: the study's safety functions (ISO/TS 15066
speed and separation monitoring) concern people near robots; keeping arms apart is the allocation's job.

Over 500 lines on purpose: :class:`Cell` is one state (the agents' runtime states, the scene, the monitors'
last records) that the long step, its still-step shortcut and the still spans all read and write, and the
shortcuts must return the long way's records themselves (they are compared by identity); split across
modules, each part would reach into the others' private state. What has a job of its own already lives
apart: the records, the scene, the separation monitoring, the span timers and the viewer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from operator import is_

import numpy as np

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.cell.records import (
    OBSERVED,
    CellObservation,
    HumanCommand,
    HumanStatus,
    PflPair,
    RobotCommand,
    RobotPlan,
    RobotStatus,
    record,
)
from fatigue_auction.twin.cell.scene import Scene
from fatigue_auction.twin.cell.separation import Separation, sweep_human, sweep_robot
from fatigue_auction.twin.cell.span_timers import clock_span, dwell_span, work_span
from fatigue_auction.twin.cycle_class import SEVERITY
from fatigue_auction.twin.distance import Proximity
from fatigue_auction.twin.human_body import REGION, HumanAvatar, HumanState, Posture, WalkPath, posture
from fatigue_auction.twin.layout import HOME, CellLayout, agent_name, path_length
from fatigue_auction.twin.pfl import PflParams, speed_cap
from fatigue_auction.twin.robot import Motion, Robot, RobotState
from fatigue_auction.twin.safety import (
    SEMAPHORE,
    SafetyParams,
    classify,
    classify_pfl,
    protective_distance,
    slowdown_distance,
    speed_scale,
    stop_distance,
)
from fatigue_auction.twin.scenario import Scenario, load_scenario
from fatigue_auction.twin.sim import Simulator

SCALE_MEMO = 1 << 16  # speed scales remembered (see Cell._speed_scale) before the memo starts afresh
SEMAPHORE_RGBA = {"green": (0.1, 0.8, 0.1, 1), "orange": (1.0, 0.55, 0.0, 1), "red": (0.9, 0.1, 0.1, 1)}


@dataclass(frozen=True)
class FastPaths:
    """The shortcuts of :meth:`Cell.advance`. Each gives the observations of the long way, bit for bit, only
    sooner; all are on by default, and switching one off (the cross-check tests do) takes the long way.

    - ``still_steps``: a step without commands in which, as known before it starts, no agent moves (robots
      idle or dwelling, humans idle or working in the posture they ended the last step in) runs only the
      agents' timers and reports the last step's records again;
    - ``still_pairs``: a robot-human pair whose two agents held the poses they ended the last step in is
      as far apart as measured then: no bounds, no query.

    Each one earns its place in a replay of recorded episodes (``bench/cell_replay.py``).
    """

    still_steps: bool = True
    still_pairs: bool = True

    @classmethod
    def none(cls) -> FastPaths:
        """Every shortcut off: the long way."""
        return cls(still_steps=False, still_pairs=False)


class _Arm:
    """One robot and what the cell knows of it: joint angles per station it can reach, why it cannot reach
    the others, and its motions cached per (start, station)."""

    def __init__(self, index: int, robot: Robot, home: np.ndarray, layout: CellLayout) -> None:
        self.index, self.robot = index, robot
        self.q_station: dict[str, np.ndarray] = {HOME: home}
        self.unreachable: dict[str, str] = {}
        for name, st in layout.robot_stations.items():
            # IK once per station (seeded from home, so the solution is the same every run).
            solution = robot.ik(st.tool, home)
            if solution.problem is None:
                self.q_station[name] = solution.q
            else:
                self.unreachable[name] = f"{st.tool} is {solution.problem}"
        self.known = (HOME, *layout.robot_stations)
        self.motions: dict[tuple[str, str], Motion] = {}
        self.base = robot.sim.base_pose(robot.name)[0]  # fixed

    def check(self, station: str) -> None:
        """KeyError for a station the layout does not have, ValueError for one this robot cannot reach."""
        if station in self.q_station:
            return
        if station in self.unreachable:
            raise ValueError(
                f"robot {self.index} cannot plan robot station '{station}': from its base at "
                f"{tuple(map(float, self.base))} the tool point {self.unreachable[station]}"
            )
        raise KeyError(f"unknown robot station '{station}' (known: {', '.join(self.known)})")


class Cell:
    """The human-robot cell as a kinematic twin in PyBullet (DIRECT unless ``gui``).

    It holds M robots and N humans (``agents.robots``, ``agents.humans``); every call that concerns one
    agent names it by index (``robot=i``, ``human=j``, ``robots={i: ...}``). ``fast_paths`` switches the
    shortcuts of :meth:`advance` (see :class:`FastPaths`; they never change an observation).
    """

    def __init__(
        self, scenario: Scenario | None = None, gui: bool = False, fast_paths: FastPaths = FastPaths()
    ) -> None:
        scenario = scenario or load_scenario()
        self.layout = CellLayout.from_scenario(scenario)
        self.safety = SafetyParams.from_scenario(scenario)
        self.pfl = PflParams.from_scenario(scenario)
        self.fast_paths = fast_paths
        self.sim = Simulator(gui=gui)
        for name, (center, size) in self.layout.obstacles().items():
            self.sim.add_box(name, center, size)
        self.home = np.radians(self.layout.robot_home_deg)
        lay = self.layout
        self._arms = [
            _Arm(
                i,
                Robot(self.sim, base, lay.speed_fraction, lay.energy_sample_hz, agent_name("robot", i)),
                self.home,
                lay,
            )
            for i, base in enumerate(lay.robot_bases[: lay.robots])
        ]
        for name in lay.robot_stations:
            if all(name in arm.unreachable for arm in self._arms):
                reasons = "; ".join(f"robot {arm.index}: {arm.unreachable[name]}" for arm in self._arms)
                raise ValueError(f"robot station '{name}' is out of reach of every robot ({reasons})")
        self.robots = [arm.robot for arm in self._arms]
        self.avatars = [HumanAvatar(self.sim, lay.human_body, agent_name("human", j)) for j in range(lay.humans)]
        for j in range(lay.humans):
            self.sim.add_marker(agent_name("semaphore", j), (0, 0, -5), 0.07, SEMAPHORE_RGBA["green"])
        self.scene = Scene(self.robots, self.avatars)
        self.separation = Separation(self.sim, self.scene, lay.human_body.forearm, fast_paths.still_pairs)
        self._scales: dict[tuple[float, float, str], float] = {}  # see _speed_scale
        self.still_steps_taken = 0  # steps the still_steps shortcut answered, for tests and benchmarks
        self._walks: dict[tuple[str, str], float] = {}  # (start, station) -> walking seconds
        # Per (robot, human station): the body regions of a human working there within the robot's reach.
        # Per human station with a hand-over point: the body regions a robot in joint work there can reach.
        self._reachable = {station: self._regions_in_reach(station) for station in lay.handovers}
        # Per (robot, human station with a hand-over point the robot reaches): the arm's clearance there.
        self.handover_clearances = {
            (arm.index, station): self._clearance(arm, station)
            for station, pose in lay.handovers.items()
            for arm in self._arms
            if pose in arm.q_station
        }
        for (i, station), gap in self.handover_clearances.items():
            if gap < lay.handover_clearance_m:
                raise ValueError(
                    f"cell.handovers.{station}: robot {i} at '{lay.handovers[station]}' comes within {gap:.3f} m "
                    f"of a human working at '{station}', less than cell.handover_clearance_m "
                    f"({lay.handover_clearance_m} m)"
                )
        for station, pose in lay.handovers.items():
            if all(pose not in arm.q_station for arm in self._arms):
                raise ValueError(f"cell.handovers.{station}: no robot reaches '{pose}'")
        self.reset(0)

    @property
    def n_robots(self) -> int:
        return len(self._arms)

    @property
    def n_humans(self) -> int:
        return len(self.avatars)

    @property
    def robot_states(self) -> tuple[RobotState, ...]:
        """Every robot's runtime state (joints, motion, timers), to read."""
        return tuple(self._rs)

    @property
    def human_states(self) -> tuple[HumanState, ...]:
        """Every human's runtime state (position, path, timers), to read."""
        return tuple(self._hs)

    # -- lifecycle ------------------------------------------------------------------------------------
    def reset(self, seed: int) -> CellObservation:
        """Robots at home and idle, humans idle at their start stations.

        The cell itself draws no random numbers (the kinematics are deterministic); ``seed`` is recorded
        so that a master can reset every component the same way.
        """
        self.seed = seed
        self.time_s = 0.0
        self._rs = [RobotState(self.home.copy()) for _ in self._arms]
        starts = self.layout.human_starts
        self._hs = [HumanState(starts[j], self.layout.station(starts[j])) for j in range(self.n_humans)]
        self.scene.forget()
        # Per agent, the last status record of a still step (robots) or of any step (humans), with what it
        # was made of (see _advance_still and _human_statuses).
        self._still_status: list[tuple | None] = [None] * self.n_robots
        self._human_status: list[tuple | None] = [None] * self.n_humans
        self._still_obs: tuple | None = None  # the last still step's records, closest pair and observed values
        self._repeatable = False  # the last step was a still step that the next still steps repeat
        for i in range(self.n_robots):
            self.scene.show_robot(i, self._rs[i].q)
        postures = [self._posture(j) for j in range(self.n_humans)]
        for j in range(self.n_humans):
            self.scene.show_human(j, postures[j])
        # Exact closest pairs of the current state (the speed scales of the first step use them).
        rows = self.separation.reset([r.q for r in self._rs], postures)
        self._end_tool = [self.sim.link_pose(arm.robot.name, arm.robot.tool_link)[0] for arm in self._arms]
        # Per robot, the last speed limits and zones computed, with what they were computed from.
        self._limits: list[tuple[tuple | None, list[float]]] = [(None, [])] * self.n_robots
        self._zones: list[tuple[tuple | None, tuple[float, float, float]]] = [(None, (0.0, 0.0, 0.0))] * self.n_robots
        p, status = self.safety, []
        best: tuple[Proximity, int, int] | None = None  # the closest pair, its robot and human
        stop = stop_distance(0.0, p)
        for i, row in enumerate(rows):
            j = min(range(self.n_humans), key=lambda j: row[j].distance)
            if best is None or row[j].distance < best[0].distance:
                best = (row[j], i, j)
            status.append(
                RobotStatus(
                    HOME,
                    False,
                    False,
                    False,
                    1.0,
                    0.0,
                    self._end_tool[i],
                    row[j].distance,
                    j,
                    protective_distance(0.0, p),
                    stop,
                    slowdown_distance(stop, "green", p),
                    "safe",
                    row[j].distance,
                    math.inf,
                    0.0,
                    math.inf,
                )
            )
        assert best is not None  # a cell has a robot
        return self._observation(
            status,
            self._human_statuses([False] * self.n_humans),
            (best[0], best[1], best[2], self.separation.end_posture[best[2]]),
            self.n_robots * self.n_humans,
        )

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- planning -------------------------------------------------------------------------------------
    def human_walking_of(self, human: int) -> bool:
        """Human ``human`` is on the way to a station (not working there)."""
        return self._hs[self._index("human", human, self.n_humans)].walking

    def human_time_left(self, human: int) -> tuple[float, float]:
        """Human ``human``'s command as it stands: (walking seconds, work seconds) left of it ((0, 0) with none)."""
        hu = self._hs[self._index("human", human, self.n_humans)]
        if not hu.busy:
            return 0.0, 0.0
        path = hu.path
        walk = (path.length - hu.s) / self.layout.human_body.walking_speed if hu.walking and path is not None else 0.0
        return walk, hu.dwell_left

    def robot_places(self, robot: int) -> tuple[str, ...]:
        """Where robot ``robot``'s arm physically is: the station it stands or works at, or every end of the
        move it is on (held by the separation monitor or not), whatever it has been commanded since."""
        return self._rs[self._index("robot", robot, self.n_robots)].places

    def human_place(self, human: int) -> str | None:
        """The station human ``human`` stands at (None while it walks)."""
        return self._hs[self._index("human", human, self.n_humans)].at_station

    def reachable_regions(self, human_station: str) -> tuple[str, ...]:
        """The body regions of a human working at ``human_station`` (in its reaching posture) that a robot in
        joint work there can reach: a link's bounding box within ``pfl.workspace_m`` of the station's hand-over
        point, sorted by name. KeyError for a station without a hand-over point."""
        self.layout.handover(human_station)  # KeyError, naming cell.handovers
        return self._reachable[human_station]

    def pfl_limit(self, human_station: str) -> tuple[float, str]:
        """The power-and-force-limiting speed cap of a robot working with a human at ``human_station``: the
        lowest transient-contact v_max (m/s) among the body regions it can reach there, and that region.
        ValueError if it reaches none (a hand-over point without a shared workspace)."""
        regions = self.reachable_regions(human_station)
        try:
            return speed_cap(regions, self.pfl)
        except ValueError:
            raise ValueError(
                f"cell.handovers.{human_station}: no body region of a human working there is within "
                f"pfl.workspace_m ({self.pfl.workspace_m} m) of the hand-over point: no shared workspace"
            ) from None

    def _clearance(self, arm: _Arm, human_station: str) -> float:
        """The smallest distance between the arm at ``human_station``'s hand-over point and a human working there
        (in its reaching posture)."""
        arm.robot.set_configuration(arm.q_station[self.layout.handovers[human_station]])
        self.scene.forget(arm.robot.name)
        o = self.avatars[0]
        o.apply(o.reaching(self.layout.station(human_station)))
        self.scene.forget(o.name)
        gaps = [
            found[0]
            for link in arm.robot.collision_links
            for human_link in o.collision_links
            if (found := self.sim.closest(arm.robot.name, link, o.name, human_link, 2.0)) is not None
        ]
        return min(gaps, default=2.0)

    def _regions_in_reach(self, human_station: str) -> tuple[str, ...]:
        o = self.avatars[0]
        point = np.asarray(self.layout.robot_station(self.layout.handover(human_station)).tool)
        o.apply(o.reaching(self.layout.station(human_station)))
        self.scene.forget(o.name)
        regions = set()
        for link, (lo, hi) in zip(o.collision_links, self.sim.aabbs(o.name, o.collision_links), strict=True):
            nearest = np.clip(point, lo, hi)  # the box's point nearest the hand-over point
            if math.dist(nearest, point) <= self.pfl.workspace_m:
                regions.add(REGION[o.segments[link]])
                if link in o.forearm_links:  # (the forearm's capsule carries the hand)
                    regions.add("hand")
        return tuple(sorted(regions))

    def robot_can_reach(self, robot: int, station: str) -> bool:
        """Whether robot ``robot`` can plan tasks at ``station`` (its IK reaches the tool point from its base);
        KeyError for a station the layout does not have."""
        arm = self._arms[self._index("robot", robot, self.n_robots)]
        if station in arm.unreachable:
            return False
        arm.check(station)  # KeyError for a station the layout does not have
        return True

    def station_distance(self, robot_station: str, human_station: str) -> float:
        """Metres from the robot's tool point at ``robot_station`` to the work point of ``human_station``
        (for the bids' proximity term)."""
        tool = self.layout.robot_station(robot_station).tool
        return math.dist(tool, self.layout.station(human_station).reach)

    def motion(self, start: str, station: str, *, robot: int) -> Motion:
        """Robot ``robot``'s move from ``start`` to ``station``, planned once per pair and kept."""
        return self._motion(self._arms[self._index("robot", robot, self.n_robots)], start, station)

    def _motion(self, arm: _Arm, start: str, station: str) -> Motion:
        key = (start, station)
        if key not in arm.motions:
            for name in key:
                arm.check(name)
            arm.motions[key] = arm.robot.plan(arm.q_station[start], arm.q_station[station])
            self.scene.forget(arm.robot.name)  # planning poses the arm: the scene no longer shows its state
        return arm.motions[key]

    def plan_moves(self) -> None:
        """Plan every station-to-station move of every robot now (the cell keeps each one), so that a
        campaign worker pays for them once, when it builds its cell, not inside the cycles of its episodes."""
        for arm in self._arms:
            for start in arm.q_station:
                for station in arm.q_station:
                    self._motion(arm, start, station)

    def plan_robot_task(self, station: str, dwell_s: float, start: str | None = None, *, robot: int) -> RobotPlan:
        """Time and energy of robot ``robot`` going from ``start`` (default: its current target) to
        ``station`` and working there for ``dwell_s``; the travel part is computed once per (start, station).
        ValueError, naming robot and station, if the robot cannot reach either station."""
        if dwell_s < 0:
            raise ValueError(f"dwell_s must be >= 0, got {dwell_s}")
        i = self._index("robot", robot, self.n_robots)
        start = self._rs[i].station if start is None else start
        m = self._motion(self._arms[i], start, station)
        duration = m.duration_s + dwell_s
        energy = m.energy_j + self.layout.standby_power_w * duration
        return RobotPlan(station, start, m.duration_s, dwell_s, duration, m.energy_j, energy)

    def plan_human_path(self, station: str, start: str | None = None, *, human: int) -> float:
        """Walking seconds for human ``human`` from ``start`` (default: where it is now) to ``station``."""
        hu = self._hs[self._index("human", human, self.n_humans)]
        if start is None:
            path = self.layout.walking_path(hu.xy, station, hu.at_station)
            return path_length(path) / self.layout.human_body.walking_speed
        key = (start, station)  # station to station: fixed geometry, computed once (bids ask every cycle)
        if key not in self._walks:
            path = self.layout.walking_path(self.layout.station(start).stand, station, start)
            self._walks[key] = path_length(path) / self.layout.human_body.walking_speed
        return self._walks[key]

    # -- stepping -------------------------------------------------------------------------------------
    def advance(
        self,
        h: float,
        *,
        robots: Mapping[int, RobotCommand] | None = None,
        humans: Mapping[int, HumanCommand] | None = None,
        semaphores: Sequence[str] | None = None,
        pfl: Mapping[int, PflPair] | None = None,
    ) -> CellObservation:
        """Move the cell on by ``h`` seconds; a command is a new assignment for the agent of its index (None
        or absent: carry on). ``semaphores`` gives every human's colour (one per human; default: all
        green). ``pfl`` names, per robot, the joint task's partner it works with in power and force limiting
        this step (default: none; the robot's speed and separation monitoring leaves that human out, its speed
        is capped at the pair's ``v_max``, and their contact at or below it is ``intended_contact``).
        IndexError for an agent index the cell does not have; ValueError for a station the robot cannot
        reach, a negative dwell or cap, an unknown colour or a step ``h`` <= 0.
        """
        if not h > 0:
            raise ValueError(f"step h must be > 0, got {h}")
        colours = self._colours(semaphores)
        robot_cmds = self._commands("robot", robots, self.n_robots)
        human_cmds = self._commands("human", humans, self.n_humans)
        pairs = self._pfl_pairs(pfl)
        self._repeatable = False
        if not robot_cmds and not human_cmds and self.fast_paths.still_steps:
            obs = self._advance_still(h, colours, pairs)
            if obs is not None:
                self.still_steps_taken += 1
                # The next still steps report this observation again, unless an agent finished in this one.
                self._repeatable = not any(r.done for r in obs.robots) and not any(hu.done for hu in obs.humans)
                return obs
        # Every command is checked before any is carried out: a bad one leaves the cell as it was.
        for kind, cmds in ((AgentKind.ROBOT, robot_cmds), (AgentKind.HUMAN, human_cmds)):
            for index, cmd in cmds.items():
                if cmd.dwell_s < 0:
                    raise ValueError(f"{kind} dwell_s must be >= 0, got {cmd.dwell_s}")
                if kind is AgentKind.ROBOT:
                    self._arms[index].check(cmd.station)
                else:
                    self.layout.station(cmd.station)
        for i, cmd in robot_cmds.items():
            self._assign_robot(i, cmd)
        for j, cmd in human_cmds.items():
            self._assign_human(j, cmd)
        p, nr, nh, sep = self.safety, self.n_robots, self.n_humans, self.separation

        # Speed scales, decided from the separations at the end of the last step.
        plans = []  # per robot: travelling, scale, scaled peak speed, slow-down distance, motion time, motion
        for i, r in enumerate(self._rs):
            travelling, motion = r.travelling, r.motion
            v_r = motion.peak_speed if travelling and motion is not None else 0.0
            last = sep.last[i]
            pair = pairs.get(i)
            if p.monitoring and travelling:
                key = (tuple(last), v_r, tuple(colours), pair)  # a stopped or far robot asks the same again
                if self._limits[i][0] != key:
                    # (the partner in power and force limiting is not monitored: contact with it is allowed)
                    self._limits[i] = (
                        key,
                        [
                            1.0 if pair is not None and j == pair.human else self._speed_scale(last[j], v_r, colours[j])
                            for j in range(nh)
                        ],
                    )
                limits = self._limits[i][1]
            else:
                limits = [1.0] * nh
            # The human that limits the speed most (ties: the closest) sets the slow-down band reported.
            bind = 0 if nh == 1 else min(range(nh), key=lambda j: (limits[j], last[j]))
            scale = limits[bind]
            if pair is not None and travelling and v_r * scale > pair.v_max:  # the PFL speed cap
                scale = pair.v_max / v_r
            v_r *= scale
            plans.append((travelling, scale, v_r, self._zones_at(i, v_r, colours[bind]), r.t, r.motion, r.busy))

        n = p.substeps
        dt = h / n
        lay = self.layout
        sweeps = [sweep_robot(self._rs[i], n, dt, plans[i][1]) for i in range(nr)]
        walks = [
            sweep_human(
                self._hs[j],
                self.avatars[j],
                n,
                dt,
                lay.stations,
                lay.human_body.walking_speed,
                lay.human_body.reach_blend_s,
            )
            for j in range(nh)
        ]
        qs = [sweep[0] for sweep in sweeps]
        postures = [walk[0] for walk in walks]
        moving, robot_still = sep.moving_pairs(qs, [sweep[1] for sweep in sweeps], postures)
        # Every sub-step is checked through the capsule bounds (exact for capsules and spheres). The end of
        # the step is measured exactly in PyBullet for every pair that moved; so is any earlier sub-step and
        # human whose bound could undercut the robot's smallest exact distance found so far, so each
        # robot's minimum distance, contacts and violations are exact.
        if any(moving):
            bounds, ends = sep.measure_ends(moving, qs, postures)
        else:  # a still cell: every distance is the last step's
            bounds, ends = [{}] * nr, sep.end_prox
        measured = sum(len(row) for row in moving)
        tools = []
        for i, arm in enumerate(self._arms):
            if not robot_still[i]:
                self.scene.show_robot(i, qs[i][-1])
                self._end_tool[i] = self.sim.link_pose(arm.robot.name, arm.robot.tool_link)[0]
            tools.append(self._end_tool[i])
        status = []
        overall: tuple[Proximity, int, int, int] | None = None  # the closest pair: robot, human, instant
        for i in range(nr):
            best, j_best, k_best, earlier = sep.closest(i, moving[i], bounds[i], ends[i], qs[i], postures)
            measured += earlier
            if overall is None or best.distance < overall[0].distance:
                overall = (best, i, j_best, k_best)
            travelling, scale, v_r, (stop, slow, protective), t_before, motion_before, was_busy = plans[i]
            r = self._rs[i]
            energy = self.layout.standby_power_w * h
            if motion_before is not None:
                end = r.t if r.motion is motion_before else motion_before.duration_s
                if end != t_before:  # (else the motion's energy did not change: + 0.0)
                    energy += r.energy_at(motion_before, end) - r.energy_at(motion_before, t_before)
            moved, done = sweeps[i][1], sweeps[i][2]
            speed = v_r if travelling else 0.0
            pair = pairs.get(i)
            throttled = travelling and scale < 1.0
            ssm: Proximity | None = best
            partner: Proximity | None = None
            if pair is None:
                verdict = classify(best.contact, best.distance, stop, moved, throttled)
            else:
                # The closest pair over all humans is the closest of its own group (the partner's or the
                # others'); the other group's is measured on its own.
                others = [j for j in range(nh) if j != pair.human]
                group = [pair.human] if j_best != pair.human else others
                found = None
                if group:
                    found, _, _, extra = sep.closest(i, moving[i], bounds[i], ends[i], qs[i], postures, among=group)
                    measured += extra
                ssm, partner = (best, found) if j_best != pair.human else (found, best)
                assert partner is not None  # (the partner is a human of the cell)
                ssm_verdict = (
                    classify(ssm.contact, ssm.distance, stop, moved, throttled)
                    if ssm is not None
                    else ("throttled" if throttled else "safe")
                )
                verdict = classify_pfl(ssm_verdict, partner.contact, speed, pair.v_max)
            status.append(
                record(
                    RobotStatus,
                    station=r.station,
                    active=was_busy or r.busy,
                    moving=moved,
                    done=done,
                    speed_scale=scale,
                    energy_j=energy,
                    tool=tools[i],
                    min_distance=best.distance,
                    closest_human=j_best,
                    protective_distance=protective,
                    stop_distance=stop,
                    slowdown_distance=slow,
                    cycle_class=verdict,
                    ssm_distance=math.inf if ssm is None else ssm.distance,
                    pfl_distance=math.inf if partner is None else partner.distance,
                    speed=speed,
                    pfl_v_max=math.inf if pair is None else pair.v_max,
                )
            )
        sep.end_step(ends, qs, postures)
        self.time_s += h
        assert overall is not None  # a cell has a robot
        best, i, j, k = overall
        if best.human_link in self.avatars[j].forearm_links:
            self.scene.show_human(j, postures[j][k])  # the hand test reads the elbow at the closest instant
        if self.sim.gui:
            self._draw_semaphores(colours)
        return self._observation(
            status, self._human_statuses([walk[1] for walk in walks]), (best, i, j, postures[j][k]), measured
        )

    def _speed_scale(self, distance: float, v_r: float, colour: str) -> float:
        """:func:`speed_scale` under this cell's ``[safety]``, remembered per (distance, speed, colour): a pure
        function, and a robot's row of limits is asked again whenever any of its pairs moved, while most of its
        other pairs (a human at work, an arm at rest) give the same distance as before."""
        key = (distance, v_r, colour)
        scale = self._scales.get(key)
        if scale is None:
            if len(self._scales) >= SCALE_MEMO:  # (bounded: a long episode asks ever new distances)
                self._scales.clear()
            scale = self._scales[key] = speed_scale(distance, v_r, colour, self.safety)
        return scale

    def _zones_at(self, i: int, v_r: float, colour: str) -> tuple[float, float, float]:
        """Robot ``i``'s (stop, slow-down, protective) distances at scaled peak speed ``v_r`` and the binding
        human's ``colour``, remembered for the last pair asked (they change only when the speed does)."""
        key = (v_r, colour)
        if self._zones[i][0] != key:
            p = self.safety
            stop = stop_distance(v_r, p)
            self._zones[i] = (key, (stop, slowdown_distance(stop, colour, p), protective_distance(v_r, p)))
        return self._zones[i][1]

    def _advance_still(self, h: float, colours: list[str], pairs: Mapping[int, PflPair]) -> CellObservation | None:
        """:meth:`advance` without commands for a step in which, as known before it starts, no agent moves:
        every robot idle or dwelling at its station, every human idle or working in the posture it ended
        the last step in (not reaching, or the reach blend complete and the dwell not ending in this step,
        where the arm would drop). The agents' own timer routines and the same observation as the long way,
        whose still-cell branch this is; None (nothing changed) if some agent may move."""
        n = self.safety.substeps
        dt = h / n
        rs, hs, sep = self._rs, self._hs, self.separation
        for r, q in zip(rs, sep.end_q, strict=True):
            if r.travelling or r.q is not q:
                return None
        blend_s = self.layout.human_body.reach_blend_s
        work = []  # per human at work: its index, worked and dwell left after the step, whether it finished
        for j, hu in enumerate(hs):
            if not hu.busy:
                continue
            if hu.walking or (hu.reach and hu.worked / blend_s < 1.0):
                return None
            worked, left, done = hu.work_timers(dt, n)
            if done and hu.reach:
                return None
            work.append((j, worked, left, done))
        human_done = [False] * len(hs)
        for j, worked, left, done in work:
            hu = hs[j]
            hu.worked, hu.dwell_left, hu.busy, human_done[j] = worked, left, not done, done
        energy = self.layout.standby_power_w * h
        ends, nh = sep.end_prox, len(hs)
        status = []
        overall: tuple[Proximity, int, int] | None = None  # the closest pair, its robot and human
        for i, r in enumerate(rs):
            was_busy = r.busy
            done = was_busy and r.dwell(dt, n)
            # Not travelling: no human limits the speed; the closest one sets the slow-down band.
            bind = 0 if nh == 1 else min(range(nh), key=sep.last[i].__getitem__)
            zones = self._zones_at(i, 0.0, colours[bind])
            row = ends[i]
            j_best = 0 if nh == 1 else min(range(nh), key=lambda j: row[j].distance)
            best = row[j_best]
            if overall is None or best.distance < overall[0].distance:
                overall = (best, i, j_best)
            # A robot still step after step reports the same record: kept while what it is made of is.
            pair = pairs.get(i)
            tool, rest = self._end_tool[i], (r.station, was_busy, done, energy, j_best, pair)
            kept = self._still_status[i]
            if kept is None or not (kept[0] is best and kept[1] is tool and kept[2] is zones and kept[3] == rest):
                stop, slow, protective = zones
                if pair is None:
                    ssm_d, pfl_d = best.distance, math.inf
                    verdict = classify(best.contact, best.distance, stop, False, False)
                else:  # (not travelling: speed 0, within any cap)
                    others = [row[j] for j in range(nh) if j != pair.human]
                    ssm = min(others, key=lambda prox: prox.distance) if others else None
                    ssm_d, pfl_d = math.inf if ssm is None else ssm.distance, row[pair.human].distance
                    ssm_verdict = "safe" if ssm is None else classify(ssm.contact, ssm.distance, stop, False, False)
                    verdict = classify_pfl(ssm_verdict, row[pair.human].contact, 0.0, pair.v_max)
                kept = self._still_status[i] = (
                    best,
                    tool,
                    zones,
                    rest,
                    RobotStatus(
                        r.station,
                        was_busy,
                        False,
                        done,
                        1.0,
                        energy,
                        tool,
                        best.distance,
                        j_best,
                        protective,
                        stop,
                        slow,
                        verdict,
                        ssm_d,
                        pfl_d,
                        0.0,
                        math.inf if pair is None else pair.v_max,
                    ),
                )
            status.append(kept[4])
        self.time_s += h
        assert overall is not None  # a cell has a robot
        best, i, j = overall
        posture = sep.end_posture[j]
        if best.human_link in self.avatars[j].forearm_links:
            self.scene.show_human(j, posture)
        if self.sim.gui:
            self._draw_semaphores(colours)
        humans = self._human_statuses(human_done)
        # The same records and closest pair as the last still step: the same observation but for the time.
        kept = self._still_obs
        if (
            kept is not None
            and kept[0] is best
            and kept[1] is posture
            and kept[2] == (i, j)
            and all(map(is_, status, kept[3]))
            and all(map(is_, humans, kept[4]))
        ):
            return record(CellObservation, time_s=self.time_s, **kept[5])
        obs = self._observation(status, humans, (best, i, j, posture), 0)
        self._still_obs = (best, posture, (i, j), status, humans, {f: getattr(obs, f) for f in OBSERVED[1:]})
        return obs

    def still_steps_ahead(self, h: float, limit: int) -> int:
        """How many of the next steps, at most ``limit``, are still steps in which no agent finishes, if no
        command comes: the steps that :meth:`skip_still` may cross at once. 0 unless the last step was a
        still step in which nothing finished (its observation is the one such steps repeat)."""
        if not self._repeatable or limit <= 0:
            return 0
        n = self.safety.substeps
        dt = h / n
        blend_s = self.layout.human_body.reach_blend_s
        steps = limit
        for r, q in zip(self._rs, self.separation.end_q, strict=True):
            if r.travelling or r.q is not q:
                return 0
            if r.busy:
                steps = min(steps, dwell_span(r.dwell_left, dt, n, steps)[0])
        for hu in self._hs:
            if hu.busy:
                if hu.walking or (hu.reach and hu.worked / blend_s < 1.0):
                    return 0
                steps = min(steps, work_span(hu.worked, hu.dwell_left, dt, n, steps)[0])
        return steps

    def skip_still(self, h: float, steps: int) -> CellObservation:
        """Cross ``steps`` still steps at once, as many as :meth:`still_steps_ahead` allows or fewer: the same
        timers and clock as ``steps`` calls of :meth:`advance` without commands, and the observation of the
        last one. The scene is not redrawn (nothing in it moves)."""
        if not 0 < steps <= self.still_steps_ahead(h, steps):
            raise ValueError(f"cannot skip {steps} still steps from t = {self.time_s} s")
        n = self.safety.substeps
        dt = h / n
        for r in self._rs:
            if r.busy:
                _, r.dwell_left = dwell_span(r.dwell_left, dt, n, steps)
        for hu in self._hs:
            if hu.busy:
                _, hu.worked, hu.dwell_left = work_span(hu.worked, hu.dwell_left, dt, n, steps)
        self.time_s = clock_span(self.time_s, h, steps)
        self.still_steps_taken += steps
        kept = self._still_obs
        assert kept is not None  # the last step was a still step (still_steps_ahead says so)
        return record(CellObservation, time_s=self.time_s, **kept[5])

    def _index(self, kind: str, index: object, count: int) -> int:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < count:
            raise IndexError(f"{kind} index {index!r} out of range: the cell has {count} {kind}(s)")
        return int(index)

    def _pfl_pairs(self, pfl: Mapping[int, PflPair] | None) -> dict[int, PflPair]:
        if not pfl:
            return {}
        pairs = self._commands("robot", pfl, self.n_robots)
        for pair in pairs.values():
            self._index("human", pair.human, self.n_humans)
            if not pair.v_max >= 0:
                raise ValueError(f"a PFL speed cap must be >= 0 m/s, got {pair.v_max}")
        return pairs

    def _commands(self, kind: str, many: Mapping | None, count: int) -> dict:
        if not many:
            return {}
        return {self._index(kind, i, count): c for i, c in many.items() if c is not None}

    def _colours(self, semaphores: Sequence[str] | None) -> list[str]:
        colours = ["green"] * self.n_humans if semaphores is None else list(semaphores)
        if len(colours) != self.n_humans:
            raise ValueError(f"semaphores must give one colour per human ({self.n_humans}), got {len(colours)}")
        for c in colours:
            if c not in SEMAPHORE_RGBA:
                raise ValueError(f"semaphore must be one of {', '.join(SEMAPHORE)}, got {c!r}")
        return colours

    def _assign_robot(self, i: int, cmd: RobotCommand) -> None:
        r, arm = self._rs[i], self._arms[i]
        if r.travelling:  # re-targeted mid-move: plan from where the arm is (not cached)
            motion = arm.robot.plan(r.q, arm.q_station[cmd.station])
            self.scene.forget(arm.robot.name)
        else:
            motion = self._motion(arm, r.station, cmd.station)
        r.assign(motion, cmd.station, cmd.dwell_s)

    def _assign_human(self, j: int, cmd: HumanCommand) -> None:
        hu = self._hs[j]
        hu.assign(
            WalkPath(self.layout.walking_path(hu.xy, cmd.station, hu.at_station)), cmd.station, cmd.dwell_s, cmd.reach
        )

    # -- poses and observations -----------------------------------------------------------------------
    def _posture(self, j: int) -> Posture:
        return posture(self.avatars[j], self._hs[j], self.layout.stations, self.layout.human_body.reach_blend_s)

    def _show_state(self) -> None:
        for i, r in enumerate(self._rs):
            self.scene.show_robot(i, r.q)
        for j in range(self.n_humans):
            self.scene.show_human(j, self._posture(j))

    def _human_statuses(self, human_done: list[bool]) -> list[HumanStatus]:
        """Every human's status at the end of the step (``human_done``: whose command finished in it)."""
        pelvis = self.layout.human_body.pelvis_height
        humans = []
        for j, hu in enumerate(self._hs):
            walking = hu.walking
            # A human that stays where it is reports the same record again.
            xy, rest = hu.xy, (hu.station, walking, hu.busy and not walking, human_done[j])
            kept = self._human_status[j]
            if kept is None or not (kept[0] is xy and kept[1] == rest):
                kept = self._human_status[j] = (xy, rest, HumanStatus(*rest, (xy[0], xy[1], pelvis)))
            humans.append(kept[2])
        return humans

    def _observation(
        self,
        robots: list[RobotStatus],
        humans: list[HumanStatus],
        closest: tuple[Proximity, int, int, Posture],
        measured: int,
    ) -> CellObservation:
        best, i, j, posture = closest
        in_pfl = [r for r in robots if r.pfl_v_max != math.inf]
        pfl = min(in_pfl, key=lambda r: r.pfl_distance) if in_pfl else None  # the PFL robot closest to its partner
        return record(
            CellObservation,
            time_s=self.time_s,
            min_distance=best.distance,
            closest_region=self.separation.region(best, j, posture),
            closest_human_link=self.avatars[j].link_names[best.human_link],
            closest_robot_link=self._arms[i].robot.link_names[best.robot_link],
            protective_distance=max(r.protective_distance for r in robots),
            cycle_class=min((r.cycle_class for r in robots), key=SEVERITY.index),
            ssm_distance=min(r.ssm_distance for r in robots),
            pfl_distance=pfl.pfl_distance if pfl is not None else math.inf,
            pfl_speed=pfl.speed if pfl is not None else 0.0,
            pfl_v_max=pfl.pfl_v_max if pfl is not None else math.inf,
            robot_energy_j=sum(r.energy_j for r in robots),
            substeps_measured=measured,
            robots=tuple(robots),
            humans=tuple(humans),
        )

    # -- pictures -------------------------------------------------------------------------------------
    def _draw_semaphores(self, colours: Sequence[str | None]) -> None:
        """Each human's colour above its head (None: hidden)."""
        for j, (o, colour) in enumerate(zip(self.avatars, colours, strict=True)):
            marker = agent_name("semaphore", j)
            if colour is None:
                self.sim.set_base_pose(marker, (0, 0, -5), (0, 0, 0, 1))
                continue
            head, _ = self.sim.link_pose(o.name, o.head_link)
            self.sim.set_base_pose(marker, (head[0], head[1], head[2] + 0.35), (0, 0, 0, 1))
            self.sim.set_color(marker, SEMAPHORE_RGBA[colour])

    def render(
        self, role: str, semaphore: str = "green", width: int = 320, height: int = 240, *, human: int
    ) -> np.ndarray:
        """A snapshot (height x width x 3 uint8) of human ``human`` working at ``role``'s station, the
        robots and the other humans in their current poses and ``semaphore`` drawn above its head
        (software renderer)."""
        if semaphore not in SEMAPHORE_RGBA:
            raise ValueError(f"semaphore must be one of {', '.join(SEMAPHORE)}, got {semaphore!r}")
        j = self._index("human", human, self.n_humans)
        st, o = self.layout.station(role), self.avatars[j]
        self._show_state()
        o.apply(o.reaching(st))
        self.scene.forget(o.name)
        self._draw_semaphores([semaphore if k == j else None for k in range(self.n_humans)])
        # Look at the work from the human's left, a little behind, high enough to see the robot.
        yaw = st.facing
        target = ((st.stand[0] + st.reach[0]) / 2, (st.stand[1] + st.reach[1]) / 2, 1.0)
        eye = (target[0] + 2.2 * math.cos(yaw + 2.0), target[1] + 2.2 * math.sin(yaw + 2.0), 1.9)
        image = self.sim.render(width, height, eye, target)
        self._show_state()  # back to the simulated state
        self._draw_semaphores([None] * self.n_humans)
        return image
