"""The fixed-step co-simulation master: observe -> auction -> act -> step -> log, every h = 1/f seconds.

The master sees observations and commands only: the cell (PyBullet) and the humans' fatigue (FMUs) sit
behind their own classes, the auction behind plain arrays (``allocators``, ``oracle``). An episode is
deterministic given (scenario, method, seed); the wall-clock timings it measures go to their own log.

Timing of one cycle at t = k h:
1. observe: release the products due, read each human's fatigue (FMU outputs after the last step);
2. auction (every cycle, or on events): price the pending tasks, allocate (with the shield: among the
   admissible bids only), check against the oracle; the agents' queues are replaced by the winners (a task
   not yet started may move to another agent);
3. act: an idle agent starts the head of its queue (a joint task: its robot travels, then its human walks in
   and both work); each human's FMU load is that of the activity the cell reported for the last step (work at
   a station, or rest while idle or walking);
4. step: FMU doStep(h) for every region unit, then the cell advances h (sub-step safety checks inside);
5. log the cycle; tasks the cell reports finished are completed in the workflow.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from fatigue_auction.allocators import ALLOCATORS, Allocation, warm_up
from fatigue_auction.allocators.agents import JOINT, AgentKind, agent_id
from fatigue_auction.allocators.baseline import baseline_assign
from fatigue_auction.allocators.bids import TERMS, BidConfig, BidWeights
from fatigue_auction.allocators.round_builder import BidderView, Pricing, RoundBuilder, RoundInstance, TaskView
from fatigue_auction.allocators.rules import fastest_assign, threshold_assign
from fatigue_auction.twin.breaks import BreaksConfig
from fatigue_auction.twin.episode_log import EpisodeLog
from fatigue_auction.twin.human import HumanFatigue
from fatigue_auction.twin.layout import HOME
from fatigue_auction.twin.scenario import Scenario, ScenarioError, require
from fatigue_auction.twin.semaphore import COLOURS, SemaphoreConfig
from fatigue_auction.twin.shield import SUFFIX as SHIELD_SUFFIX
from fatigue_auction.twin.shield import Shield, ShieldConfig, split_method
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig

METHODS = ("baseline", "fastest", "threshold", "paper", "los", "local_search", "lp_greedy", "exact")
RULES = ("baseline", "fastest", "threshold")  # the rule-based methods (allocators/baseline.py, rules.py)
GREEDY = ("paper", "los", "local_search")  # run and logged on every round, whatever the method


def check_method(name: str) -> None:
    """A ValueError for a name that is not one of ``METHODS``, with or without the shield's suffix."""
    if split_method(name)[0] not in METHODS:
        raise ValueError(f"unknown method '{name}' (known: {', '.join(METHODS)}, each also with {SHIELD_SUFFIX})")


def check_methods(names: Sequence[str]) -> None:
    """A ValueError unless ``names`` holds at least one method and each is known (:func:`check_method`)."""
    if not names:
        raise ValueError("no method given")
    for name in names:
        check_method(name)


@dataclass(frozen=True)
class EpisodeConfig:
    frequency_hz: float
    cycles: int
    cadence: Literal["cycle", "event"]
    # Seconds left out of the steady-state throughput; "auto": the first product's shortest flow time
    # (WorkflowConfig.flow_time_s, the first product enters at t = 0).
    warmup_s: float | Literal["auto"]

    def __post_init__(self) -> None:
        require(self.frequency_hz > 0, "frequency_hz", "must be > 0")
        require(self.cycles >= 1, "cycles", "must be >= 1")
        require(self.warmup_s == "auto" or self.warmup_s >= 0, "warmup_s", 'must be >= 0 or "auto"')


@dataclass(frozen=True)
class AgentsConfig:
    humans: int
    robots: int
    human_horizon_s: float
    robot_horizon_s: float
    station_interlock_m: float
    step_aside_after_s: float

    def __post_init__(self) -> None:
        require(self.humans >= 1, "humans", "the cell needs at least one human")
        require(self.robots >= 1, "robots", "the cell needs at least one robot")
        require(self.human_horizon_s > 0, "human_horizon_s", "must be > 0")
        require(self.robot_horizon_s > 0, "robot_horizon_s", "must be > 0")
        require(self.station_interlock_m >= 0, "station_interlock_m", "must be >= 0")
        require(self.step_aside_after_s >= 0, "step_aside_after_s", "must be >= 0")

    def horizon(self, kind: AgentKind) -> float:
        return self.human_horizon_s if kind is AgentKind.HUMAN else self.robot_horizon_s


@dataclass(frozen=True)
class HumanConfig:
    fatigue_start: float
    skill: int
    walk_speed_m_s: float
    # Per human (empty: 1 for all): a factor on every task's loads (a novice strains more) and on its work
    # time (a novice is slower), on top of skill.
    load_factors: list[float] = field(default_factory=list)
    time_factors: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        require(0 <= self.fatigue_start < 1, "fatigue_start", "must be in [0, 1)")
        require(self.skill in (0, 1, 2), "skill", "must be 0, 1 or 2")
        require(self.walk_speed_m_s > 0, "walk_speed_m_s", "must be > 0")
        for name in ("load_factors", "time_factors"):
            require(all(f > 0 for f in getattr(self, name)), name, "every factor must be > 0")

    def factors(self, name: str, humans: int, source: str) -> list[float]:
        """``load_factors`` or ``time_factors`` for ``humans`` humans (1 each when the list is empty); a
        ScenarioError naming ``source`` and the key for a list of another length."""
        factors = getattr(self, name)
        if len(factors) not in (0, humans):
            raise ScenarioError(f"{source}: human.{name}: needs one factor per human ({humans}) or none")
        return list(factors) if factors else [1.0] * humans


@dataclass(frozen=True)
class OracleConfig:
    every: int
    time_limit_s: float

    def __post_init__(self) -> None:
        require(self.every >= 1, "every", "must be >= 1")
        require(self.time_limit_s > 0, "time_limit_s", "must be > 0")


@dataclass(frozen=True)
class EpisodeOptions:
    """Per-run choices that are not part of the scenario (the command line's)."""

    method: str = "paper"
    seed: int = 0
    cycles: int | None = None  # overrides episode.cycles
    oracle: Literal["highs", "cvxpy", "off"] = "highs"
    oracle_every: int | None = None  # overrides oracle.every
    cadence: Literal["cycle", "event"] | None = None
    engine: Literal["step", "event"] | None = None  # None: "event" for the event cadence, else "step"
    fatigue_fmu: str | None = None
    fmu_map: str | None = None
    isolate_fmu: bool = False
    fmu_params: dict[str, Any] | None = None  # --fmu-param, over the scenario's [fatigue.parameters]
    fmi_interface: Literal["cs", "me"] | None = None  # None: the FMU's Co-Simulation interface if it has one
    strict_fmu: bool = False  # --strict: refuse an FMU with advisory findings too
    gui: bool = False
    gui_speed: float = 1.0  # --gui-speed: x real time (inf: as fast as possible)

    def __post_init__(self) -> None:
        check_method(self.method)
        if self.oracle not in ("highs", "cvxpy", "off"):
            raise ValueError(f"oracle must be highs, cvxpy or off, got {self.oracle!r}")
        if self.engine not in (None, "step", "event"):
            raise ValueError(f"engine must be step or event, got {self.engine!r}")
        if self.fmi_interface not in (None, "cs", "me"):
            raise ValueError(f"fmi_interface must be cs or me, got {self.fmi_interface!r}")
        if not self.gui_speed > 0:  # (NaN too)
            raise ValueError(f"gui_speed must be > 0 (or inf: as fast as possible), got {self.gui_speed!r}")


@dataclass
class JointRun:
    """A task a human and a robot do together: the robot travels to its pose first ("travel"); when it is there
    ("ready") the human walks to its station while the robot waits, then both work ("work"); the task is done
    when both are."""

    human: int  # agent indices
    robot: int
    phase: Literal["travel", "ready", "work"] = "travel"
    done: set[int] = field(default_factory=set)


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


class _IdleCell(threading.local):
    """The cell of this thread's last finished episode, for the next one: a campaign worker builds the
    PyBullet scene and plans the robots' moves once, not per episode (``Cell.reset`` returns it to its
    start). One with another layout or safety section is closed and replaced; a failed episode's cell is not
    kept."""

    cell = None

    def take(self, scenario: Scenario):
        from fatigue_auction.twin.cell import Cell  # here, not at import: the campaign driver never builds a cell
        from fatigue_auction.twin.layout import CellLayout
        from fatigue_auction.twin.safety import SafetyParams

        cell, self.cell = self.cell, None
        if cell is not None and (cell.layout, cell.safety) == (
            CellLayout.from_scenario(scenario),
            SafetyParams.from_scenario(scenario),
        ):
            return cell
        if cell is not None:
            cell.close()
        cell = Cell(scenario)
        cell.plan_moves()
        return cell

    def give_back(self, cell) -> None:
        if self.cell is not None:
            self.cell.close()
        self.cell = cell


_IDLE_CELL = _IdleCell()


class Episode:
    """One episode of the co-simulation. ``run()`` returns the episode's log."""

    def __init__(self, scenario: Scenario, options: EpisodeOptions) -> None:
        self.scenario, self.options = scenario, options
        self.episode = scenario.section("episode", EpisodeConfig)
        self.agents_cfg = scenario.section("agents", AgentsConfig)
        self.human_cfg = scenario.section("human", HumanConfig)
        self._time_factor = self.human_cfg.factors("time_factors", self.agents_cfg.humans, scenario.source)
        self._load_factor = self.human_cfg.factors("load_factors", self.agents_cfg.humans, scenario.source)
        self.semaphore = scenario.section("semaphore", SemaphoreConfig)
        self.breaks = scenario.section("breaks", BreaksConfig)
        self.oracle_cfg = scenario.section("oracle", OracleConfig)
        self.weights = scenario.section("auction", BidWeights)
        self.bids = scenario.section("bids", BidConfig)
        self.workflow_cfg = WorkflowConfig.from_scenario(scenario)
        self.h = 1.0 / self.episode.frequency_hz
        self.cycles = options.cycles or self.episode.cycles
        self.cadence = options.cadence or self.episode.cadence
        self.oracle_every = options.oracle_every or self.oracle_cfg.every
        self.engine = options.engine or ("event" if self.cadence == "event" else "step")
        self.method, suffix = split_method(options.method)
        shield = scenario.section("shield", ShieldConfig)
        # The shield, if the method's suffix or the scenario asks for it (twin/shield.py)
        self.shield = Shield(shield, self.semaphore.red_min, self.h) if suffix or shield.enabled else None
        if self.engine == "event" and self.cadence != "event":
            raise ValueError(
                "the event engine needs the event cadence (--cadence event): with an auction every "
                "cycle no step is still"
            )
        self.agents: list[AgentState] = []
        for kind, count in ((AgentKind.HUMAN, self.agents_cfg.humans), (AgentKind.ROBOT, self.agents_cfg.robots)):
            for slot in range(count):
                self.agents.append(AgentState(agent_id(kind, slot), kind, len(self.agents), slot))
        self.cell = None
        self.humans: dict[int, HumanFatigue] = {}
        self.oracle = None
        self.log = EpisodeLog(self.cycles)
        self._last_obs = None
        self._distance: dict[tuple[str, str], float] = {}
        self._views: dict[int, TaskView] = {}  # per pending task: its view is fixed while it waits
        self._rounds = RoundBuilder(self.weights, self.bids)
        self._fatigue: dict[int, float] = {}  # the humans' fatigue observed this cycle (for the pricing)
        self._checked_revision = -1  # the workflow revision the conservation check last saw
        self._loads_of: dict[int, int | None] = {}  # per human: the task whose loads its FMUs have (None: rest)
        self._colours_before: list[int] | None = None  # the humans' colours the last cycle observed
        self._on_break: list[bool] = [False] * self.agents_cfg.humans  # per human: on a break this cycle
        self._freed = True  # an agent finished in the last cycle (the first cycle auctions)
        self._stepper = None  # the event engine's FMU span stepper
        self.cycles_spanned = 0  # cycles the event engine crossed in still spans
        self._held_since: dict[int, float] = {}  # per robot slot: since when the monitor holds it still en route
        self._now = 0.0  # the time of the round being priced (the shield's look-ahead starts there)
        self._joint_queued: dict[int, tuple[int, int]] = {}  # task -> (human, robot) of its winning joint bid
        self._joint: dict[int, JointRun] = {}  # the joint tasks started, by task id

    # ------------------------------------------------------------------ set-up and tear-down
    def _open(self) -> None:
        seeds = np.random.SeedSequence(self.options.seed).spawn(1)
        self.workflow = Workflow(self.workflow_cfg, np.random.default_rng(seeds[0]))
        from fatigue_auction.twin.fatigue_setup import human_fatigue

        warm_up()  # the allocators' compiled kernels load (or compile) here, not inside the first timed round
        if self.options.gui:
            from fatigue_auction.twin.cell import Cell

            self.cell = Cell(self.scenario, gui=True)
            # --gui: the window's camera, labels and texts, and the pace a person can follow (see _watch).
            from fatigue_auction.twin.cell.viewer import Viewer
            from fatigue_auction.twin.pacer import Pacer

            self._viewer, self._pacer = Viewer(self.cell.sim, self.cell.layout), Pacer(self.options.gui_speed)
            self._viewer.start()
        else:
            self.cell = _IDLE_CELL.take(self.scenario)
        self._last_obs = self.cell.reset(self.options.seed)
        self._price = self._pricing()
        o = self.options
        for agent in self.agents:
            if agent.kind is AgentKind.HUMAN:
                self.humans[agent.index] = human_fatigue(
                    self.scenario,
                    self.workflow_cfg.regions,
                    self.human_cfg.fatigue_start,
                    o.fatigue_fmu,
                    o.fmu_map,
                    o.isolate_fmu,
                    name=agent.id,
                    fmu_params=o.fmu_params,
                    interface=o.fmi_interface,
                    strict=o.strict_fmu,
                    load_factor=self._load_factor[agent.slot],
                )
        if self.engine == "event":
            from fatigue_auction.fmus.span import SpanStepper

            self._stepper = SpanStepper(
                [list(op.units.values()) for op in self.humans.values()],
                self.semaphore.green_max,
                self.semaphore.red_min,
            )
            regions = list(next(iter(self.humans.values())).units)
            n = len(regions)
            self._region_units = {r: [k * n + i for k in range(len(self.humans))] for i, r in enumerate(regions)}
        if self.options.oracle != "off" or self.method == "exact":
            from fatigue_auction.oracle import CvxpyOracle, EnumerationLimits, HighsOracle

            limit = self.oracle_cfg.time_limit_s
            # Tied optima: the exact method allocates the oracle's winners, so HiGHS's MIP picks among them (the
            # exact method is "HiGHS as the allocator"); the other methods use only the optimum's value, the
            # same for every tied allocation, so the branch and bound's own choice is enough.
            ties = EnumerationLimits() if self.method == "exact" else EnumerationLimits(tie_tol=0.0)
            self.oracle = (
                CvxpyOracle(time_limit=limit)
                if self.options.oracle == "cvxpy"
                else HighsOracle(time_limit=limit, enumeration=ties)
            )

    def close(self, failed: bool = False) -> None:
        for op in self.humans.values():
            op.close()
        self.humans = {}
        if self.cell is not None:
            if failed or self.options.gui:
                self.cell.close()
            else:
                _IDLE_CELL.give_back(self.cell)
            self.cell = None

    # ------------------------------------------------------------------ the loop
    def run(self, progress: Callable[[float], None] | None = None) -> EpisodeLog:
        """Run the episode; ``progress`` (if given) is called with the simulated seconds done, once per
        simulated minute and at the end (for a progress bar over a long episode)."""
        report_every = max(1, round(60.0 / self.h))
        try:
            self._open()
            cycle, next_report = 0, report_every
            while cycle < self.cycles:
                quiet = self._cycle(cycle)
                cycle += 1
                if quiet and self._stepper is not None and cycle < self.cycles:
                    cycle += self._span(cycle)
                if self.options.gui:  # --gui: show the cycle (or the span's end), wait for the wall clock
                    self._watch(cycle * self.h)
                if progress is not None and (cycle >= next_report or cycle == self.cycles):
                    progress(cycle * self.h)
                    next_report = (cycle // report_every + 1) * report_every
        except BaseException:
            self.close(failed=True)
            raise
        self.close()
        return self.log

    def _cycle(self, cycle: int) -> bool:
        """One cycle, step by step; True when it was quiet: no command, no load change, a still step in the
        cell in which nothing finished. Then the next cycles are still until a release, a completion or a
        colour change (the event engine's span)."""
        t = cycle * self.h
        timer = self.log.timer(cycle)
        # 1. observe
        newly_ready = self.workflow.release_due(t)
        fatigue = {i: op.fatigue for i, op in self.humans.items()}
        colours = [self.semaphore.colour(f) for f in fatigue.values()]
        on_break = [self.breaks.on_break(k, t) for k in range(len(self._on_break))]
        breaks_changed, self._on_break = on_break != self._on_break, on_break
        timer.lap("fmu")
        # 2. auction
        due = (
            self.cadence == "cycle"
            or bool(newly_ready)
            or self._freed
            or colours != self._colours_before
            or breaks_changed
        )
        pending = self.workflow.pending() if due else []
        n_bids = self._auction(cycle, t, fatigue, pending, timer) if pending else 0
        self._colours_before = colours
        # 3. act
        robots, humans = self._dispatch(t, fatigue)
        loads_changed = self._set_loads()
        timer.lap("bidding")
        # 4. step
        for op in self.humans.values():
            op.step(self.h)
        timer.lap("fmu")
        still_before = self.cell.still_steps_taken
        obs = self.cell.advance(self.h, robots=robots, humans=humans, semaphores=[COLOURS[c] for c in colours])
        self._last_obs = obs
        timer.lap("cell")
        t_end = (cycle + 1) * self.h  # not t + h: the same float as the next cycle's t
        self._freed = self._complete(obs, t_end)
        # 5. log (the state after the step)
        regions, after, each = self._logged_fatigue()
        self.log.cycle(
            cycle, t_end, after, self.semaphore.colour(after), obs, self.workflow, n_bids > 0, n_bids, regions, each
        )
        self._check_conservation(cycle)
        timer.lap("logging")
        return not (robots or humans or loads_changed or self._freed) and self.cell.still_steps_taken > still_before

    def _span(self, first: int) -> int:
        """Cross the still span that begins at cycle ``first`` (the cycle before it was quiet) at once: the
        cycles in which, step by step, nothing would be released, no auction would be due, no agent would
        start, move or finish. Returns the number of cycles crossed (0: cycle ``first`` is not still).

        Step by step, each such cycle observes the fatigue, finds no auction due and nothing to dispatch,
        steps the FMUs and the cell's timers, and logs a row whose only changing columns are the time and the
        fatigue. Here the FMUs are stepped in one compiled loop that stops at the first colour change (the
        next cycle auctions), the cell's timers in one call, and the rows are logged as arrays.
        """
        h, started = self.h, time.perf_counter()
        colours = [self.semaphore.colour(op.fatigue) for op in self.humans.values()]
        if colours != self._colours_before:  # cycle `first` auctions
            return 0
        last = min(
            self.workflow.first_release_cycle(first, self.cycles, h),
            *(self.breaks.first_change_cycle(k, first, self.cycles, h) for k in range(len(self._on_break))),
        )
        limit = self.cell.still_steps_ahead(h, last - first)
        if limit <= 0:
            return 0
        values = self._stepper.step(h, limit, colours)  # steps x units, human after human
        steps = len(values)
        fmu_done = time.perf_counter()
        obs = self._last_obs = self.cell.skip_still(h, steps)
        cell_done = time.perf_counter()
        regions = {r: values[:, cols].max(axis=1) for r, cols in self._region_units.items()}
        each = values.reshape(steps, len(self.humans), -1).max(axis=2)  # each human's: the largest of its units
        after = each.max(axis=1)  # the most tired human's
        colour = self.semaphore.colours(after)
        t_end = np.arange(first + 1, first + steps + 1) * h  # (cycle + 1) * h, as step by step
        self.log.still_cycles(
            first, t_end, after, colour, obs, self.workflow, regions, list(each.T) if len(self.humans) > 1 else None
        )
        self.cycles_spanned += steps
        self.log.add_wall(
            first, fmu=fmu_done - started, cell=cell_done - fmu_done, logging=time.perf_counter() - cell_done
        )
        return steps

    def _logged_fatigue(self) -> tuple[dict[str, float], float, list[float] | None]:
        """Per region, overall and per human, the fatigue the cycle log records: with several humans, per
        region the largest value, the most tired one's fatigue and each one's (None with one human)."""
        if len(self.humans) == 1:
            (op,) = self.humans.values()
            return op.region_fatigue(), op.fatigue, None
        regions: dict[str, float] = {}
        for op in self.humans.values():
            for r, v in op.region_fatigue().items():
                regions[r] = max(v, regions.get(r, 0.0))
        each = [op.fatigue for op in self.humans.values()]
        return regions, max(each), each

    # ------------------------------------------------------------------ auction
    def _task_views(self, pending: list[int]) -> list[TaskView]:
        views = self._views
        out = []
        for i in pending:
            view = views.get(i)
            if view is None:
                task = self.workflow.tasks[i]
                tt = self.workflow_cfg.tasks[task.type]
                loads = {r: tl[task.complexity] for r, tl in tt.loads.items()}
                view = views[i] = TaskView(
                    id=i,
                    human_station=tt.human_station,
                    robot_station=tt.robot_station,
                    product=task.product,
                    order=task.id,
                    ready_t=task.ready_t,
                    complexity=task.complexity,
                    human_s=task.human_s,
                    robot_work_s=task.robot_s,
                    loads=loads,
                    joint_loads=self._joint_loads(loads) if tt.joint else None,
                    joint_time=self.workflow_cfg.joint_time_factor,
                )
            out.append(view)
        return out

    def _joint_loads(self, loads: dict[str, float]) -> dict[str, float]:
        """A task's loads on the human in the collaborative mode."""
        return {r: v * self.workflow_cfg.joint_load_factor for r, v in loads.items()}

    def _task_loads(self, task_id: int) -> dict[str, float]:
        """The loads a running task puts on its human (lighter when done jointly)."""
        task = self.workflow.tasks[task_id]
        loads = {r: v[task.complexity] for r, v in self.workflow_cfg.tasks[task.type].loads.items()}
        return self._joint_loads(loads) if task_id in self._joint else loads

    def _bidders(self, t: float) -> list[BidderView]:
        # A task longer than the horizon, taken when idle, leaves no capacity until it nears its end.
        # A human on a break bids on nothing: no capacity, and not idle (an idle bidder may take a long task).
        return [
            BidderView(a.index, a.kind, a.slot, a.station, 0.0, False)
            if self._resting(a)
            else BidderView(
                a.index,
                a.kind,
                a.slot,
                a.station,
                max(0.0, self.agents_cfg.horizon(a.kind) - a.remaining(t)),
                a.current is None,
            )
            for a in self.agents
        ]

    def _resting(self, agent: AgentState) -> bool:
        """A human on a break."""
        return agent.kind is AgentKind.HUMAN and self._on_break[agent.slot]

    def _work_s(self, human: AgentState, drawn_s: float, fatigue: float) -> float:
        """A human's work time for a task drawn at ``drawn_s``: slower when tired, faster when skilled, times
        its own time factor."""
        return self.workflow_cfg.human_duration(drawn_s, fatigue, self.human_cfg.skill) * self._time_factor[human.slot]

    def _human_stations(self) -> list[str]:
        """Where the humans are working or heading (the robots' proximity term looks there)."""
        return [a.station for a in self.agents if a.kind is AgentKind.HUMAN and a.current is not None and a.station]

    def _pricing(self) -> Pricing:
        """The round's measurements; the fatigue-dependent ones read this cycle's ``self._fatigue``."""
        cell, humans = self.cell, self.humans
        plans: dict[tuple, tuple[float, float] | None] = {}  # from a given start the plan is fixed geometry

        def robot_plan(robot: int, station: str, work_s: float, start: str | None) -> tuple[float, float] | None:
            key = (robot, station, work_s, start)
            if key not in plans:
                if not cell.robot_can_reach(robot, station):
                    priced = None
                else:
                    plan = cell.plan_robot_task(station, work_s, start, robot=robot)
                    priced = plan.duration_s, plan.energy_j
                if start is None:  # from wherever the robot is now: not kept
                    return priced
                plans[key] = priced
            return plans[key]

        return Pricing(
            robot_plan=robot_plan,
            walk_time=lambda human, station, start: cell.plan_human_path(station, start, human=human),
            human_work=lambda index, drawn: self._work_s(self.agents[index], drawn, self._fatigue[index]),
            station_distance=cell.station_distance,
            fatigue_now=lambda index: self._fatigue[index],
            predict_fatigue=lambda index, plans: humans[index].predict_many(plans),
            shield_peaks=None if self.shield is None else self._shield_peaks,
        )

    def _shield_peaks(self, index: int, plans: list[list[tuple[float, dict, float]]]) -> list[float]:
        """The shield's peak fatigue of human ``index`` over each plan of (walk s, loads, drawn work s) tasks
        that would follow its running task, at this round's time ``self._now``. Pessimistic where the plan is
        not known: the running task's remainder counts as work under its loads, and each task takes the work
        time of a human at the shield's limit (a human is slower when tired and starts a task at or below it)."""
        a, limit = self.agents[index], self.shield.limit
        prefix = []
        if a.current is not None and a.remaining(self._now) > 0.0:
            prefix = [(0.0, self._task_loads(a.current), a.remaining(self._now))]
        return self.shield.peaks(
            self.humans[index],
            [prefix + [(walk, loads, self._work_s(a, drawn, limit)) for walk, loads, drawn in plan] for plan in plans],
        )

    def _auction(self, cycle: int, t: float, fatigue: dict[int, float], pending: list[int], timer) -> int:
        """One auction round over the ``pending`` tasks; returns the number of bids (0 when nothing could be
        bid on). With the shield the round is the one of the admissible bids, and the method's choice without
        the shield is logged against it (the proposals table)."""
        for a in self.agents:
            a.queue = []  # the round re-allocates every task not yet started
        self._joint_queued = {}
        self._now = t
        if self.method in RULES:
            self._rule(cycle, t, pending, fatigue)
            return 0
        self._fatigue = fatigue
        rnd = self._rounds.build(t, self._task_views(pending), self._bidders(t), self._human_stations(), self._price)
        timer.lap("bidding")
        if rnd is None:
            return 0
        unshielded = None  # the round with the bids the shield refuses, if it refuses any
        if self.shield is not None:
            admissible = [not p > self.shield.limit for p in rnd.peaks]  # (NaN: a robot's bid)
            if not all(admissible):
                unshielded, rnd = rnd, rnd.subset(admissible)
        if rnd.instance.n_bids == 0:
            self._log_proposals(cycle, unshielded, self._choose(unshielded), rnd, None)
            timer.lap("bidding")
            return 0
        inst = rnd.instance
        method = self.method
        # The method's own allocator first (its latency is the one logged), then the other greedies.
        order = [method] + [g for g in GREEDY if g != method] if method in ALLOCATORS else list(GREEDY)
        greedy: dict[str, Allocation] = {}
        t0 = time.perf_counter()
        greedy[order[0]] = ALLOCATORS[order[0]](inst)
        allocator_s = time.perf_counter() - t0
        timer.lap("allocator")
        for name in order[1:]:
            greedy[name] = ALLOCATORS[name](inst)
        timer.lap("allocator_crosscheck")
        incumbent = max(greedy.values(), key=lambda a: a.welfare).winners
        checked, lp = None, math.nan
        if method == "exact" or (self.oracle is not None and self.log.n_rounds % self.oracle_every == 0):
            checked, lp = self.oracle.check(inst, incumbent)
            timer.lap("oracle")
        if method == "exact":
            # The exact method allocates the oracle's optimum; its latency is the whole exact check.
            chosen = Allocation(np.asarray(checked.winners, dtype=np.int64), float(checked.objective))
            allocator_s = checked.ms / 1e3
        else:
            chosen = greedy[method]
        greedy = {name: a.welfare for name, a in greedy.items()}
        self._queue_winners(rnd, chosen)
        timer.lap("bidding")
        if self.shield is not None:
            self._log_proposals(
                cycle, unshielded or rnd, chosen if unshielded is None else self._choose(unshielded), rnd, chosen
            )
        self.log.round(
            cycle, inst, rnd.task_ids, self.options.method, chosen, allocator_s, greedy, checked, lp, rnd.bid_partner
        )
        self.log.decisions(cycle, rnd, chosen, [a.id for a in self.agents], TERMS)
        timer.lap("logging")
        return inst.n_bids

    def _choose(self, rnd: RoundInstance) -> Allocation:
        """The method's allocation of a round (the exact method's: the oracle's optimum)."""
        if self.method != "exact":
            return ALLOCATORS[self.method](rnd.instance)
        incumbent = ALLOCATORS["local_search"](rnd.instance).winners
        checked, _ = self.oracle.check(rnd.instance, incumbent)
        return Allocation(np.asarray(checked.winners, dtype=np.int64), float(checked.objective))

    def _log_proposals(
        self, cycle: int, full: RoundInstance, proposed: Allocation, shielded: RoundInstance, chosen: Allocation | None
    ) -> None:
        """Log each human bid the method would win without the shield (a proposal), with its peak and whether
        the shielded allocation gives that human that bundle (if not: an intervention)."""

        def key(rnd: RoundInstance, j: int) -> tuple:  # who gets which tasks (a joint bid: its human and robot)
            return rnd.bid_agent[j], rnd.bid_partner[j], rnd.bid_tasks[j]

        won = set() if chosen is None else {key(shielded, j) for j in chosen.winners.tolist()}
        for j in sorted(proposed.winners.tolist()):
            a, partner = self.agents[full.bid_agent[j]], full.bid_partner[j]
            if a.kind is AgentKind.HUMAN:
                peak = full.peaks[j]
                who = a.id if partner < 0 else f"{a.id}+{self.agents[partner].id}"
                self.log.proposal(
                    cycle, who, full.bid_tasks[j], peak, not peak > self.shield.limit, key(full, j) not in won
                )

    def _queue_winners(self, rnd: RoundInstance, chosen: Allocation) -> None:
        # An agent works through its winning bundles in stage order, each bundle in its own order.
        tasks = self.workflow.tasks
        winners = chosen.winners.tolist()
        winners.sort(key=lambda j: (tasks[rnd.bid_tasks[j][0]].stage, rnd.bid_tasks[j][0]))
        for j in winners:
            self.agents[rnd.bid_agent[j]].queue.extend(rnd.bid_tasks[j])
            if rnd.bid_partner[j] >= 0:  # a joint bid: one task, in both agents' queues
                self.agents[rnd.bid_partner[j]].queue.extend(rnd.bid_tasks[j])
                self._joint_queued[rnd.bid_tasks[j][0]] = (rnd.bid_agent[j], rnd.bid_partner[j])

    def _rule(self, cycle: int, t: float, pending: list[int], fatigue: dict[int, float]) -> None:
        """Queue the ``pending`` tasks by the method's rule (``RULES``), from the rules' own time estimates. The
        options are the agents and, for tasks that may be done jointly, every pair of a human and a robot. With
        the shield a human may not be given a task whose peak fatigue passes the limit; each task the rule would
        give a human (alone or with a robot) without the shield is logged as a proposal."""
        views = self._task_views(pending)
        kinds = [0 if a.kind is AgentKind.HUMAN else 1 for a in self.agents]
        code = {AgentKind.HUMAN: 0, AgentKind.ROBOT: 1, JOINT: 2}
        rule = [code[self.workflow_cfg.tasks[self.workflow.tasks[v.id].type].baseline] for v in views]
        humans = [a for a in self.agents if a.kind is AgentKind.HUMAN]
        robots = [a for a in self.agents if a.kind is AgentKind.ROBOT]
        # A pair is an option when both of its agents are free: a human held for a robot that is busy elsewhere
        # would idle meanwhile.
        free = [a for a in self.agents if a.current is None and not self._resting(a)]
        pairs = (
            [(h.index, r.index) for h in humans if h in free for r in robots if r in free]
            if any(v.joint_loads is not None for v in views)
            else []
        )
        # A task an option cannot do (or reach) takes forever for it, so the rule never queues it there. Per
        # (option, task) a human takes part in: its plan for the shield (rest or walk s, loads, drawn work s).
        durations = [[math.inf] * len(views) for _ in range(len(self.agents) + len(pairs))]
        plans: dict[tuple[int, int], tuple[int, tuple[float, dict, float]]] = {}
        for a in self.agents:
            for j, v in enumerate(views):
                if a.kind is AgentKind.HUMAN and v.human_station:
                    # The rule's own estimate, blind to fatigue like the rule itself.
                    walk = self.cell.plan_human_path(v.human_station, a.station, human=a.slot)
                    durations[a.index][j] = walk + self._work_s(a, v.human_s, 0.0)
                    plans[a.index, j] = (a.index, (walk, v.loads, v.human_s))
                elif a.kind is AgentKind.ROBOT and v.robot_station:
                    plan = self._price.robot_plan(a.slot, v.robot_station, v.robot_work_s, a.station)
                    if plan is not None:  # None: out of this robot's reach
                        durations[a.index][j] = plan[0]
        for q, (hi, ri) in enumerate(pairs):  # together: the robot travels, the human walks, both work
            h, r, o = self.agents[hi], self.agents[ri], len(self.agents) + q
            for j, v in enumerate(views):
                travel = (
                    self._price.robot_plan(r.slot, v.robot_station, 0.0, r.station)
                    if v.joint_loads is not None
                    else None
                )
                if travel is not None:
                    walk = self.cell.plan_human_path(v.human_station, h.station, human=h.slot)
                    drawn = v.human_s * v.joint_time
                    durations[o][j] = travel[0] + walk + self._work_s(h, drawn, 0.0)
                    plans[o, j] = (hi, (travel[0] + walk, v.joint_loads, drawn))
        bidders = self._bidders(t)
        order, capacity, idle = [v.order for v in views], [b.capacity_s for b in bidders], [b.idle for b in bidders]

        def assign(durations: list[list[float]]) -> tuple[dict[int, list[int]], dict[int, int]]:
            """The queues, and per task position the option it went to."""
            method, joint = self.method, {}
            if method == "baseline":
                queues = baseline_assign(rule, order, durations, kinds, capacity, idle, pairs, joint)
            elif method == "fastest":
                queues = fastest_assign(order, durations, capacity, idle, pairs, joint)
            else:  # threshold: a human below the orange band, else a robot
                rested = [
                    a.kind is AgentKind.HUMAN and fatigue[a.index] <= self.semaphore.green_max for a in self.agents
                ]
                queues = threshold_assign(order, durations, kinds, capacity, rested, idle)
            owner = {p: a for a, positions in queues.items() for p in positions if p not in joint}
            owner.update({p: len(self.agents) + pairs.index(pair) for p, pair in joint.items()})
            return queues, owner

        queues, owner = proposed, proposed_owner = assign(durations)
        if self.shield is not None:
            # Only the human options the rule picks are looked ahead: one refused, the rule runs again without it,
            # until every pick is admissible. The rule takes each task's best option among those left, so this
            # gives what refusing every inadmissible option at once gives, at a fraction of the look-aheads.
            peaks: dict[tuple[int, int], float] = {}
            refused: set[tuple[int, int]] = set()
            while True:
                picked = sorted((o, p) for p, o in owner.items() if (o, p) in plans and (o, p) not in peaks)
                for index in sorted({plans[key][0] for key in picked}):
                    keys = [key for key in picked if plans[key][0] == index]
                    peaks.update(zip(keys, self._shield_peaks(index, [[plans[key][1]] for key in keys])))
                new = {key for key in picked if peaks[key] > self.shield.limit}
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
                    who = (
                        self.agents[o].id
                        if o < len(self.agents)
                        else "+".join(self.agents[i].id for i in pairs[o - len(self.agents)])
                    )
                    self.log.proposal(cycle, who, (views[p].id,), peaks[o, p], (o, p) not in refused, owner.get(p) != o)
        for index, positions in queues.items():
            self.agents[index].queue = [views[p].id for p in positions]
        for p, o in owner.items():
            if o >= len(self.agents):
                self._joint_queued[views[p].id] = pairs[o - len(self.agents)]

    # ------------------------------------------------------------------ act, step, complete
    def _dispatch(self, t: float, fatigue: dict[int, float]) -> tuple[dict[int, object], dict[int, object]]:
        """Idle agents start the first task of their queue that the station interlock allows; returns the new
        commands per robot and per human (by their number in the cell)."""
        from fatigue_auction.twin.cell import HumanCommand, RobotCommand

        robots: dict[int, object] = {}
        humans: dict[int, object] = {}
        self._work_together(fatigue, robots, humans)
        waiting: dict[AgentKind, list[str]] = {AgentKind.HUMAN: [], AgentKind.ROBOT: []}  # stations waited for
        for a in self.agents:
            if a.current is not None or not a.queue or self._resting(a):
                continue
            free = next(((k, st) for k, i in enumerate(a.queue) if (st := self._startable(a, i)) is not None), None)
            if free is None:
                waiting[a.kind].append(self._station_of(a.queue[0], a.kind))
                continue
            k, station = free
            if a.queue[k] in self._joint_queued:
                self._start_joint(a.queue[k], t, fatigue, robots)
                continue
            task = self.workflow.start(a.queue.pop(k), a.id, t)
            self._views.pop(task.id, None)
            if a.kind is AgentKind.ROBOT:
                a.expected_s = self.cell.plan_robot_task(station, task.robot_s, a.station, robot=a.slot).duration_s
                robots[a.slot] = RobotCommand(station, task.robot_s)
            else:
                work = self._work_s(a, task.human_s, fatigue[a.index])
                a.expected_s = self.cell.plan_human_path(station, a.station, human=a.slot) + work
                humans[a.slot] = HumanCommand(station, work)
            a.current, a.came_from, a.station, a.started_t = task.id, a.station, station, t
        for station in waiting[AgentKind.HUMAN]:  # robots left idle in a human's way clear it
            robots.update(self._park_robots(station))
        for station in waiting[AgentKind.ROBOT]:  # and idle humans in a robot's way step aside
            humans.update(self._step_aside(station))
        for slot, command in self._clear_held_robots(t).items():
            humans.setdefault(slot, command)
        return robots, humans

    def _startable(self, a: AgentState, task_id: int) -> str | None:
        """Where ``a`` would do ``task_id`` if it may start it now (the station interlock allows it; for a joint
        task, its partner is idle, not on a break, and has it queued too), else None."""
        station = self._station_of(task_id, a.kind)
        pair = self._joint_queued.get(task_id)
        if pair is None:
            return None if self._blocked(a, station) else station
        partner = self.agents[pair[1] if a.kind is AgentKind.HUMAN else pair[0]]
        if partner.current is not None or self._resting(partner) or task_id not in partner.queue:
            return None
        if self._blocked(a, station, partner) or self._blocked(partner, self._station_of(task_id, partner.kind), a):
            return None
        return station

    def _start_joint(self, task_id: int, t: float, fatigue: dict[int, float], robots: dict[int, object]) -> None:
        """Start a joint task: its robot travels to its pose (its human follows when the robot is there)."""
        from fatigue_auction.twin.cell import RobotCommand

        h, r = (self.agents[i] for i in self._joint_queued[task_id])
        task = self.workflow.start(task_id, f"{h.id}+{r.id}", t)
        self._views.pop(task_id, None)
        pose, station = self._station_of(task_id, AgentKind.ROBOT), self._station_of(task_id, AgentKind.HUMAN)
        travel = self.cell.plan_robot_task(pose, 0.0, r.station, robot=r.slot).duration_s
        walk = self.cell.plan_human_path(station, h.station, human=h.slot)
        work = self._work_s(h, task.human_s, fatigue[h.index]) * self.workflow_cfg.joint_time_factor
        for a, where in ((h, station), (r, pose)):
            a.queue.remove(task_id)
            a.expected_s = travel + walk + work
            a.current, a.came_from, a.station, a.started_t = task_id, a.station, where, t
        robots[r.slot] = RobotCommand(pose, 0.0)
        self._joint[task_id] = JointRun(h.index, r.index)

    def _work_together(self, fatigue: dict[int, float], robots: dict[int, object], humans: dict[int, object]) -> None:
        """The joint tasks whose robot has reached its pose: the human walks to its station and works, the robot
        waits and works there until the human is done."""
        from fatigue_auction.twin.cell import HumanCommand, RobotCommand

        for task_id, run in self._joint.items():
            if run.phase != "ready":
                continue
            h, r, task = self.agents[run.human], self.agents[run.robot], self.workflow.tasks[task_id]
            work = self._work_s(h, task.human_s, fatigue[h.index]) * self.workflow_cfg.joint_time_factor
            walk = self.cell.plan_human_path(h.station, human=h.slot)
            humans[h.slot] = HumanCommand(h.station, work)
            robots[r.slot] = RobotCommand(r.station, walk + work)
            run.phase = "work"

    def _clear_held_robots(self, t: float) -> dict[int, object]:
        """Send an idle human for whom the separation monitor has held a travelling robot still (the robot's
        closest human, speed scale 0 up to rounding) for ``agents.step_aside_after_s`` to the nearest human
        station farther from the robot's tool, clear of the robots' work and of the other humans. The interlock
        keeps work apart at the stations, not along a robot's way between them: without this an idle human
        standing near that way would hold the robot, and the work queued behind it, for good."""
        from fatigue_auction.twin.cell import HumanCommand

        commands: dict[int, object] = {}
        layout = self.cell.layout
        for r in self.agents:
            if r.kind is not AgentKind.ROBOT:
                continue
            status = self._last_obs.robots[r.slot]
            if r.current is None or status.speed_scale > 1e-9 or not self.cell.robot_states[r.slot].travelling:
                self._held_since.pop(r.slot, None)
                continue
            since = self._held_since.setdefault(r.slot, t)
            h = next(a for a in self.agents if a.kind is AgentKind.HUMAN and a.slot == status.closest_human)
            # A human waiting for its joint task's robot to reach its pose is as idle as any: it may be in the way.
            waits = h.current in self._joint and self._joint[h.current].phase == "travel"
            if t - since < self.agents_cfg.step_aside_after_s or not (h.current is None or waits) or h.slot in commands:
                continue
            here = (self._last_obs.humans[h.slot].station or h.came_from) if waits else self._place(h)
            reach = math.dist(layout.station(here).reach, status.tool)
            taken = {self._place(o) for o in self.agents if o.kind is AgentKind.HUMAN and o is not h}
            robot_places = {p for o in self.agents if o.kind is AgentKind.ROBOT for p in self._occupied(o)}
            away = [
                s
                for s in layout.stations
                if s not in taken
                and math.dist(layout.station(s).reach, status.tool) > reach
                and not any(self._conflict(p, s) for p in robot_places)
            ]
            if away:
                target = min(away, key=lambda s: (self.cell.plan_human_path(s, here, human=h.slot), s))
                commands[h.slot] = HumanCommand(target, 0.0, reach=False)
                if not waits:  # (a waiting human's station stays its joint task's)
                    h.station = target
        return commands

    def _station_of(self, task_id: int, kind: AgentKind) -> str:
        return self.workflow_cfg.tasks[self.workflow.tasks[task_id].type].station(kind)

    def _conflict(self, robot_station: str | None, human_station: str | None) -> bool:
        """A robot pose and a human station too close to be worked at once (the station interlock)."""
        if not robot_station or robot_station == HOME or not human_station:
            return False
        key = (robot_station, human_station)
        if key not in self._distance:
            self._distance[key] = self.cell.station_distance(robot_station, human_station)
        return self._distance[key] < self.agents_cfg.station_interlock_m

    def _robots_clash(self, a: str | None, b: str | None) -> bool:
        """Two robot poses too close for two arms at once (the cell does not monitor robot-robot contact)."""
        if not a or not b or HOME in (a, b):
            return False
        if a == b:
            return True
        layout = self.cell.layout
        return (
            math.dist(layout.robot_station(a).tool, layout.robot_station(b).tool) < self.agents_cfg.station_interlock_m
        )

    def _occupied(self, o: AgentState) -> tuple[str | None, ...]:
        # Where an agent works or last worked is occupied (an idle agent stays where it finished); a robot
        # running a task also occupies where its travel began, since SSM may freeze the arm on the way out.
        return (o.station, o.came_from) if o.current is not None else (self._place(o),)

    def _blocked(self, agent: AgentState, station: str, partner: AgentState | None = None) -> bool:
        """Whether the station interlock keeps ``agent`` from starting work at ``station`` (its joint task's
        ``partner`` left out: the two work side by side by design)."""
        others = [a for a in self.agents if a is not agent and a is not partner]
        if agent.kind is AgentKind.ROBOT:
            return any(
                self._conflict(station, self._place(o))
                if o.kind is AgentKind.HUMAN
                else any(self._robots_clash(station, place) for place in self._occupied(o))
                for o in others
            )
        return any(
            self._conflict(place, station) for o in others if o.kind is AgentKind.ROBOT for place in self._occupied(o)
        )

    def _park_robots(self, human_station: str) -> dict[int, object]:
        """Send idle robots that stand in the human's way to their home pose."""
        from fatigue_auction.twin.cell import RobotCommand

        commands: dict[int, object] = {}
        for r in self.agents:
            if r.kind is AgentKind.ROBOT and r.current is None and self._conflict(r.station, human_station):
                commands[r.slot] = RobotCommand(HOME, 0.0)
                r.station = HOME
        return commands

    def _place(self, agent: AgentState) -> str | None:
        """Where an agent is: its last station, or where a human starts before its first task."""
        if agent.station is None and agent.kind is AgentKind.HUMAN:
            return self.cell.layout.human_starts[agent.slot]
        return agent.station

    def _step_aside(self, robot_station: str) -> dict[int, object]:
        """Send idle humans with nothing queued that stand in a robot's way to the nearest human station clear
        of every robot's work and of the other humans (without this, a robot whose queue the idle human blocks
        would wait for good)."""
        from fatigue_auction.twin.cell import HumanCommand

        commands: dict[int, object] = {}
        robot_places = {
            robot_station,
            *(p for r in self.agents if r.kind is AgentKind.ROBOT for p in self._occupied(r)),
        }
        for h in self.agents:
            if (
                h.kind is not AgentKind.HUMAN
                or h.current is not None
                or h.queue
                or not self._conflict(robot_station, self._place(h))
            ):
                continue
            taken = {self._place(o) for o in self.agents if o.kind is AgentKind.HUMAN and o is not h}
            clear = [
                s
                for s in self.cell.layout.stations
                if s not in taken and not any(self._conflict(p, s) for p in robot_places)
            ]
            if clear:
                target = min(clear, key=lambda s: (self.cell.plan_human_path(s, self._place(h), human=h.slot), s))
                commands[h.slot] = HumanCommand(target, 0.0, reach=False)
                h.station = target
        return commands

    def _set_loads(self) -> bool:
        """Each human's FMU load: the task's loads while the cell reported it working, else rest; True if a
        load changed."""
        changed = False
        for a in self.agents:
            if a.kind is not AgentKind.HUMAN:
                continue
            task_id = a.current if a.current is not None and self._last_obs.humans[a.slot].working else None
            if a.index in self._loads_of and self._loads_of[a.index] == task_id:
                continue  # as in the last cycle: setting the same loads again would change nothing
            self._loads_of[a.index] = task_id
            changed = True
            if task_id is not None:
                self.humans[a.index].set_loads(self._task_loads(task_id))
            else:
                self.humans[a.index].set_loads({})
        return changed

    def _complete(self, obs, t: float) -> bool:
        """Finish the tasks the cell reports done; True when an agent freed up."""
        freed = False
        for a in self.agents:
            status = obs.robots[a.slot] if a.kind is AgentKind.ROBOT else obs.humans[a.slot]
            if not (status.done and a.current is not None):
                continue
            run = self._joint.get(a.current)
            if run is None:
                self.workflow.finish(a.current, t)
                self.log.task_done(self.workflow.tasks[a.current], a.id, a.kind)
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
                    self.log.task_done(self.workflow.tasks[task_id], f"{h.id}+{r.id}", JOINT)
                    del self._joint[task_id]
                    h.current = r.current = None
                    freed = True
        return freed

    def _check_conservation(self, cycle: int) -> None:
        """Every released task is waiting, ready, running or done; a running task has exactly one agent.
        Checked after every cycle that changed a task's state (the workflow's revision moved): tasks change
        state only through the workflow, and agents take and drop tasks only with it."""
        if self.workflow.revision == self._checked_revision:
            return
        self._checked_revision = self.workflow.revision
        running = [a.current for a in self.agents if a.current is not None]
        counts = self.workflow.counts()
        # One agent per running task, two (its human and its robot) for a joint one.
        agents_ok = all(running.count(i) == (2 if i in self._joint else 1) for i in set(running))
        if counts[State.RUNNING] != len(set(running)) or not agents_ok or not set(self._joint) <= set(running):
            raise RuntimeError(f"cycle {cycle}: task conservation broken ({counts}, running {running})")

    # ------------------------------------------------------------------ watching (--gui only)
    def _watch(self, t: float) -> None:
        """Hand the viewer what every agent does at simulated time ``t`` (the end of a cycle), then let the
        pacer hold the run until the wall clock reaches ``t``."""
        from fatigue_auction.twin.cell.viewer import AgentView

        obs, views = self._last_obs, []
        for a in self.agents:
            human = a.kind is AgentKind.HUMAN
            status = obs.humans[a.slot] if human else obs.robots[a.slot]
            if human:
                travelling, position = status.walking, status.position
                fatigue = self.humans[a.index].fatigue
                colour = COLOURS[self.semaphore.colour(fatigue)]
            else:
                travelling = self.cell.robot_states[a.slot].travelling  # (moving: False while SSM holds it)
                position, fatigue, colour = self.cell.layout.robot_bases[a.slot], None, None
            task = self.workflow.tasks[a.current] if a.current is not None else None
            activity = "travelling" if travelling else ("working" if task is not None else "idle")
            views.append(
                AgentView(
                    a.id,
                    a.kind.value,
                    activity,
                    status.station or a.station,
                    a.current,
                    task.type if task is not None else None,
                    fatigue,
                    colour,
                    tuple(position),
                    len(a.queue),
                )
            )
        self._viewer.show(views)
        self._pacer.pace(t)
