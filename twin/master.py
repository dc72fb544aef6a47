"""The co-simulation master: the episode's loop and its clock, observe -> bid, allocate, check -> act -> step
-> complete -> log, every h = 1/f seconds (ARCHITECTURE.md, "One master cycle").

The master sees observations and commands only: the cell (PyBullet) and the humans' fatigue (FMUs) sit
behind their own classes, the auction behind plain arrays (``allocators``, ``oracle``). It composes the
episode's parts, each with one job: the floor (:mod:`.floor`: who is where doing what, what may start), the
allocation step (:mod:`.allocation`, from the views of :mod:`.round_inputs`, with the shield's
:class:`~fatigue_auction.twin.admission.Admission`), the log (:mod:`.episode_log`) and, with ``--gui``, the
watch (:mod:`.watch`). An episode is deterministic given (scenario, method, seed); the wall-clock timings it
measures go to their own log.

Timing of one cycle at t = k h:
1. observe: release the products due, read each human's fatigue (FMU outputs after the last step) and who
   is on a break;
2. bid, allocate, check (every cycle, or on events): price the pending tasks, allocate (with the shield:
   among the admissible bids only), check against the oracle; the agents' queues are replaced by the winners
   (a task not yet started may move to another agent);
3. act: an idle agent starts the head of its queue (a joint task: its robot travels, then its human walks in
   and both work); each human's FMU load is that of the activity the cell reported for the last step (work at
   a station, or rest while idle or walking);
4. step: FMU doStep(h) for every region unit, then the cell advances h (sub-step safety checks inside);
5. complete: the tasks the cell reports finished are completed in the workflow;
6. log the cycle, then check that every task is accounted for.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fatigue_auction.allocators import warm_up
from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.allocators.bids import BidConfig
from fatigue_auction.allocators.round_builder import RoundBuilder
from fatigue_auction.twin.admission import Admission
from fatigue_auction.twin.allocation import AllocationStep, OpenRound, make_oracle
from fatigue_auction.twin.breaks import BreaksConfig
from fatigue_auction.twin.episode_config import AgentsConfig, EpisodeConfig, EpisodeOptions, HumanConfig, OracleConfig
from fatigue_auction.twin.episode_log import EpisodeLog
from fatigue_auction.twin.floor import AgentState, Floor, agents_of
from fatigue_auction.twin.human import HumanFatigue
from fatigue_auction.twin.methods import barrier_of, plugged_allocator
from fatigue_auction.twin.round_inputs import RoundInputs
from fatigue_auction.twin.round_window import RoundWindow, auction_section
from fatigue_auction.twin.scenario import Scenario
from fatigue_auction.twin.semaphore import COLOURS, SemaphoreConfig
from fatigue_auction.twin.shield import Shield, ShieldConfig, split_method
from fatigue_auction.twin.workflow import Workflow, WorkflowConfig

if TYPE_CHECKING:
    from fatigue_auction.allocators import Allocation
    from fatigue_auction.fmus.span import SpanStepper
    from fatigue_auction.twin.cell import Cell
    from fatigue_auction.twin.episode_log import CycleTimer
    from fatigue_auction.twin.estimator import ParticleFilter
    from fatigue_auction.twin.watch import Watch

__all__ = ["Episode", "EpisodeOptions"]


class _IdleCell(threading.local):
    """The cell of this thread's last finished episode, for the next one: a campaign worker builds the
    PyBullet scene and plans the robots' moves once, not per episode (``Cell.reset`` returns it to its
    start). One with another layout or safety section is closed and replaced; a failed episode's cell is not
    kept."""

    cell: Cell | None = None

    def take(self, scenario: Scenario) -> Cell:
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

    def give_back(self, cell: Cell) -> None:
        if self.cell is not None:
            self.cell.close()
        self.cell = cell


_IDLE_CELL = _IdleCell()


@dataclass
class _Observed:
    """What the first step of a cycle saw: its time and timer, each human's fatigue and colour, the pending
    tasks of its round (none when no round is due) and the round's number of bids (set by the round)."""

    t: float
    timer: CycleTimer
    fatigue: dict[int, float]
    colours: list[int]
    pending: list[int]
    judged: dict[int, float]  # each human's fatigue as the allocation sees it: its model's (the human's own)
    n_bids: int = 0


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
        self.weights, self.window_cfg = auction_section(scenario)
        self.bids = scenario.section("bids", BidConfig)
        self.workflow_cfg = WorkflowConfig.from_scenario(scenario)
        self.h = 1.0 / self.episode.frequency_hz
        self.cycles = options.cycles or self.episode.cycles
        self.cadence = options.cadence or self.episode.cadence
        self.oracle_every = options.oracle_every or self.oracle_cfg.every
        self.engine = options.engine or ("event" if self.cadence == "event" else "step")
        self.method, suffix = split_method(options.method)
        self.plugged = plugged_allocator(self.method, options.allocators)  # None: a built-in method
        self.barrier = barrier_of(scenario, self.method)  # None: bids without the fatigue barrier
        shield = scenario.section("shield", ShieldConfig)
        # The shield, if the method's suffix or the scenario asks for it (twin/shield.py)
        self.shield = Shield(shield, self.semaphore.red_min, self.h) if suffix or shield.enabled else None
        if self.shield is not None and not options.fatigue_fmu:  # (a third-party FMU's start: in _open)
            shield.check_limit(
                self.semaphore.red_min, self.human_cfg.fatigue_start, "human.fatigue_start", scenario.source
            )
        if self.engine == "event" and self.cadence != "event":
            raise ValueError(
                "the event engine needs the event cadence (--cadence event): with an auction every "
                "cycle no step is still"
            )
        self.agents = agents_of(self.agents_cfg.humans, self.agents_cfg.robots)
        self.cell: Cell | None = None
        self.humans: dict[int, HumanFatigue] = {}
        # The model the allocation (bids, the shield) judges each human by: the human itself, or under a
        # parameter spread a model with its own parameters (shield.model) and its own state (set up in _open).
        self.models: dict[int, HumanFatigue] = self.humans
        self.estimators: dict[int, ParticleFilter] | None = None  # the estimated shield's, per human
        self.log = EpisodeLog(self.cycles)
        self._colours_before: list[int] | None = None  # the humans' colours the last cycle observed
        self._freed = True  # an agent finished in the last cycle (the first cycle auctions)
        self._stepper: SpanStepper | None = None  # the event engine's FMU span stepper
        self._watch: Watch | None = None  # --gui: the window and the pace (twin/watch.py)
        self.cycles_spanned = 0  # cycles the event engine crossed in still spans

    # ------------------------------------------------------------------ set-up and tear-down
    def _open(self) -> None:
        seeds = np.random.SeedSequence(self.options.seed).spawn(1)
        self.workflow = Workflow(self.workflow_cfg, np.random.default_rng(seeds[0]))
        self.window = RoundWindow(self.window_cfg, self.workflow)
        from fatigue_auction.twin.fatigue_setup import human_fatigue, spread_names, worse_when

        warm_up()  # the allocators' compiled kernels load (or compile) here, not inside the first timed round
        if self.options.gui:
            from fatigue_auction.twin.cell import Cell
            from fatigue_auction.twin.watch import Watch

            cell = self.cell = Cell(self.scenario, gui=True)
            self._watch = Watch(cell, self.semaphore, self.options.gui_speed)
        else:
            cell = self.cell = _IDLE_CELL.take(self.scenario)
        self.floor = Floor(
            self.agents,
            self.agents_cfg,
            self.human_cfg.skill,
            self._time_factor,
            self.workflow,
            cell,
            cell.reset(self.options.seed),
        )
        o = self.options
        # Per human, the draws of the scenario's parameter spread (none without one: the nominal person).
        names = spread_names(self.scenario, o.fatigue_fmu)
        spread = self.human_cfg.parameter_spread
        self.parameter_draws = spread.multipliers(o.seed, self.agents_cfg.humans, names)
        shield_cfg = self.scenario.section("shield", ShieldConfig)
        model_factors = None  # the nominal model's: the table's parameters
        if names:
            self.models = {}
            if shield_cfg.model == "conservative":
                model_factors = shield_cfg.model_multipliers(spread, worse_when(self.scenario, o.fatigue_fmu, names))
        # The least fatigue a human can have: the project's FMUs' offset (a third-party FMU's is not known).
        floor_f = 0.0 if self.options.fatigue_fmu else self.human_cfg.fatigue_start
        estimated = self.shield is not None and self.shield.config.model == "estimated"
        if estimated:
            self.estimators = {}
        admission = (
            None if self.shield is None else Admission(self.shield, self.floor, self.models, floor_f, self.estimators)
        )
        inputs = RoundInputs(self.floor, cell, self.models, admission)

        def unit(agent: AgentState, name: str, multipliers: Mapping[str, float] | None) -> HumanFatigue:
            return human_fatigue(
                self.scenario,
                self.workflow_cfg.regions,
                self.human_cfg.fatigue_start,
                o.fatigue_fmu,
                o.fmu_map,
                o.isolate_fmu,
                name=name,
                fmu_params=o.fmu_params,
                interface=o.fmi_interface,
                strict=o.strict_fmu,
                load_factor=self._load_factor[agent.slot],
                multipliers=multipliers,
            )

        for agent in self.agents:
            if agent.kind is AgentKind.HUMAN:
                self.humans[agent.index] = unit(agent, agent.id, self.parameter_draws[agent.slot] if names else None)
                if names:  # the model: the table's parameters (or the conservative ones), its own state
                    self.models[agent.index] = unit(agent, f"{agent.id}:model", model_factors)
        if estimated:
            self._open_estimators(spread.cv)
        if self.shield is not None:  # any FMU: its fatigue at the start is where it stays at rest
            start = max(op.fatigue for op in self.humans.values())
            self.shield.config.check_limit(
                self.semaphore.red_min, start, "the fatigue the humans' FMUs start at", self.scenario.source
            )
        if self.engine == "event":
            from fatigue_auction.fmus.span import SpanStepper

            # The models (if any) after the humans: stepped with them, their colours only end a span early.
            self._stepper = SpanStepper(
                [list(op.units.values()) for op in self._stepped()],
                self.semaphore.green_max,
                self.semaphore.red_min,
            )
            regions = list(next(iter(self.humans.values())).units)
            n = len(regions)
            self._region_units = {r: [k * n + i for k in range(len(self.humans))] for i, r in enumerate(regions)}
        self.allocation = AllocationStep(
            self.method,
            o.method,
            self.floor,
            inputs,
            RoundBuilder(self.weights, self.bids, self.barrier),
            admission,
            make_oracle(o.oracle, self.method, self.oracle_cfg.time_limit_s),
            self.oracle_every,
            self.semaphore.green_max,
            self.log,
            self.plugged,
        )

    def _open_estimators(self, cv: float) -> None:
        """The estimated shield's particle filter per human, its prior the spread around the nominal model's
        parameters (read from the model's units), its start each region's MF; and the wearable's noise."""
        from fatigue_auction.fmus.bound_3ccr import parameters_of, state_of
        from fatigue_auction.twin.estimator import Nominal, ObservationConfig, ParticleFilter
        from fatigue_auction.twin.scenario_check import check_estimated

        check_estimated(self.scenario, self.options.fatigue_fmu)

        self.observation = self.scenario.section("observation", ObservationConfig)
        # Its own stream of the episode's seed (the workflow's is the first, the spread's the second).
        self._observe_rng = np.random.default_rng(np.random.SeedSequence(self.options.seed).spawn(3)[2])
        self._observe_every = self.observation.every(self.h)
        assert self.estimators is not None
        for index, model in self.models.items():
            nominal = {}
            for region, unit in model.units.items():
                p = parameters_of(unit)
                nominal[region] = Nominal(p.F, p.R, p.r, p.fatigue_offset, p.rest_threshold)
            mf0 = {region: state_of(unit).MF for region, unit in model.units.items()}
            self.estimators[index] = ParticleFilter(nominal, mf0, cv, self.observation, self._observe_rng)

    def _measure(self, index: int, fatigue: Mapping[str, float]) -> None:
        """The wearable's measurement of human ``index``'s regions (``fatigue``, the truth), given to its filter."""
        assert self.estimators is not None
        noise = self._observe_rng.standard_normal(len(fatigue)) * self.observation.noise_sd
        self.estimators[index].update({r: f + e for (r, f), e in zip(fatigue.items(), noise, strict=True)})

    def _stepped(self) -> list[HumanFatigue]:
        """The humans, then their models where those are their own."""
        humans = list(self.humans.values())
        return humans if self.models is self.humans else humans + list(self.models.values())

    def close(self, failed: bool = False) -> None:
        for op in self._stepped():
            op.close()
        self.humans = {}
        self.models = self.humans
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
        for _ in self.rounds(progress, ask=False):  # (asks nothing: runs to the end)
            pass
        return self.log

    def rounds(
        self, progress: Callable[[float], None] | None = None, ask: bool = True
    ) -> Generator[OpenRound, Allocation | None, None]:
        """The episode's loop, from set-up to tear-down. With ``ask``, every round that has bids is yielded
        before it is decided (:class:`~fatigue_auction.twin.allocation.OpenRound`) and decided by the
        allocation sent back (None: by the method; what a Gymnasium environment drives, ``fatigue_auction.gym``);
        without, the method decides every round (:meth:`run`). The log is ``self.log``."""
        report_every = max(1, round(60.0 / self.h))
        try:
            self._open()
            cycle, next_report = 0, report_every
            while cycle < self.cycles:
                if ask:
                    opened = self._observe(cycle)
                    if opened.pending:
                        step = self.allocation
                        round_ = step.open_round(cycle, opened.t, opened.judged, opened.pending, opened.timer, False)
                        if isinstance(round_, OpenRound):
                            round_ = step.close_round(round_, (yield round_))
                        assignment, opened.n_bids = round_
                        self.floor.assign(assignment)
                    quiet = self._finish(cycle, opened)
                else:
                    quiet = self._cycle(cycle)
                cycle += 1
                if quiet and self._stepper is not None and cycle < self.cycles:
                    cycle += self._span(cycle, self._stepper)
                if self._watch is not None:  # --gui: show the cycle (or the span's end), wait for the wall clock
                    self._watch.show(cycle * self.h, self.floor, self.humans)
                if progress is not None and (cycle >= next_report or cycle == self.cycles):
                    progress(cycle * self.h)
                    next_report = (cycle // report_every + 1) * report_every
        except BaseException:
            self.close(failed=True)
            raise
        self.close()

    def _cycle(self, cycle: int) -> bool:
        """One cycle of h with the method deciding its round (the table "One master cycle" in
        ARCHITECTURE.md); True when it was quiet."""
        opened = self._observe(cycle)
        if opened.pending:
            assignment, opened.n_bids = self.allocation.allocate(
                cycle, opened.t, opened.judged, opened.pending, opened.timer
            )
            self.floor.assign(assignment)
        return self._finish(cycle, opened)

    def _observe(self, cycle: int) -> _Observed:
        """Step 1 of a cycle (observe), and the pending tasks when a round is due (else none)."""
        t = cycle * self.h
        floor, timer = self.floor, self.log.timer(cycle)
        # 1. observe
        newly_ready = self.workflow.release_due(t)
        fatigue = {i: op.fatigue for i, op in self.humans.items()}
        colours = [self.semaphore.colour(f) for f in fatigue.values()]
        on_break = [self.breaks.on_break(k, t) for k in range(len(floor.on_break))]
        breaks_changed, floor.on_break = on_break != floor.on_break, on_break
        timer.lap("fmu")
        # 2. bid, allocate, check: the allocation step, when a round is due
        due = (
            self.cadence == "cycle"
            or bool(newly_ready)
            or self._freed
            or colours != self._colours_before
            or breaks_changed
            or self.window.due()
        )
        judged = fatigue if self.models is self.humans else {i: m.fatigue for i, m in self.models.items()}
        pending = self.window.tasks(self.workflow.pending()) if due else []
        return _Observed(t, timer, fatigue, colours, pending, judged)

    def _finish(self, cycle: int, opened: _Observed) -> bool:
        """Steps 3 to 6 of a cycle (act, step, complete, log), after its round; True when it was quiet."""
        t, timer, fatigue, colours, n_bids = opened.t, opened.timer, opened.fatigue, opened.colours, opened.n_bids
        floor, cell = self.floor, self.floor.cell
        self._colours_before = colours
        # 3. act
        robots, humans = floor.dispatch(t, fatigue)
        loads = floor.load_changes()
        separate = self.models is not self.humans
        estimators = self.estimators
        for index, task_loads in loads.items():
            self.humans[index].set_loads(task_loads)
            if separate:  # the model predicts from the loads the human is given
                self.models[index].set_loads(task_loads)
            if estimators is not None:
                estimators[index].set_loads(self.humans[index].project(task_loads))
        timer.lap("bidding")
        # 4. step
        for op in self._stepped() if separate else self.humans.values():
            op.step(self.h)
        if estimators is not None:
            measured = (cycle + 1) % self._observe_every == 0
            for index, est in estimators.items():
                est.advance(self.h)
                if measured:
                    self._measure(index, self.humans[index].region_fatigue())
        timer.lap("fmu")
        still_before = cell.still_steps_taken
        obs = cell.advance(
            self.h, robots=robots, humans=humans, semaphores=[COLOURS[c] for c in colours], pfl=floor.pfl_pairs()
        )
        floor.observe(obs)
        timer.lap("cell")
        # 5. complete
        t_end = (cycle + 1) * self.h  # not t + h: the same float as the next cycle's t
        self._freed, finished = floor.complete(t_end)
        # 6. log (the state after the step)
        for task, agent, kind in finished:
            self.log.task_done(task, agent, kind)
        regions, after, each = self._logged_fatigue()
        self.log.cycle(
            cycle, t_end, after, self.semaphore.colour(after), obs, self.workflow, n_bids > 0, n_bids, regions, each
        )
        floor.check_conservation(cycle)
        timer.lap("logging")
        return not (robots or humans or loads or self._freed) and cell.still_steps_taken > still_before

    def _span(self, first: int, stepper: SpanStepper) -> int:
        """Cross the still span that begins at cycle ``first`` (the cycle before it was quiet) at once: the
        cycles in which, step by step, nothing would be released, no auction would be due, no agent would
        start, move or finish. Returns the number of cycles crossed (0: cycle ``first`` is not still).
        ``stepper`` is the event engine's span stepper of the humans' FMUs.

        Step by step, each such cycle observes the fatigue, finds no auction due and nothing to dispatch,
        steps the FMUs and the cell's timers, and logs a row whose only changing columns are the time and the
        fatigue. Here the FMUs are stepped in one compiled loop that stops at the first colour change (the
        next cycle auctions), the cell's timers in one call, and the rows are logged as arrays.
        """
        h, cell, started = self.h, self.floor.cell, time.perf_counter()
        colours = [self.semaphore.colour(op.fatigue) for op in self.humans.values()]
        if colours != self._colours_before or self.window.due():  # cycle `first` auctions
            return 0
        if self.models is not self.humans:  # the models' colours, to the stepper only
            colours = colours + [self.semaphore.colour(m.fatigue) for m in self.models.values()]
        last = min(
            self.workflow.first_release_cycle(first, self.cycles, h),
            *(self.breaks.first_change_cycle(k, first, self.cycles, h) for k in range(self.agents_cfg.humans)),
        )
        limit = cell.still_steps_ahead(h, last - first)
        if limit <= 0:
            return 0
        values = stepper.step(h, limit, colours)  # steps x units, human after human (then the models)
        if self.models is not self.humans:
            values = values[:, : sum(len(op.units) for op in self.humans.values())]
        if self.estimators is not None:  # the filters step by step too, measured where the wearable measures
            self._span_estimators(first, values)
        steps = len(values)
        fmu_done = time.perf_counter()
        obs = cell.skip_still(h, steps)
        self.floor.observe(obs)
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

    def _span_estimators(self, first: int, values: np.ndarray) -> None:
        """The filters over a span's steps (their loads unchanged), given the wearable's measurements of the
        humans' fatigue in ``values`` (steps x units, human after human) at the cycles it measures: step after
        step and human after human, as cycle by cycle, so that the noise and the resampling draw the same."""
        assert self.estimators is not None
        h, every, start = self.h, self._observe_every, 0
        columns = []
        for index in self.estimators:
            regions = list(self.humans[index].units)
            columns.append((index, regions, slice(start, start + len(regions))))
            start += len(regions)
        for k in range(len(values)):
            measured = (first + k + 1) % every == 0
            for index, regions, cols in columns:
                self.estimators[index].advance(h)
                if measured:
                    self._measure(index, dict(zip(regions, values[k, cols].tolist(), strict=True)))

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
