"""The assembly workflow: products arriving at a takt, their tasks, precedence and the life of each task.

A product is one task of every task type of the scenario; a product's tasks in stage s become ready when all
its tasks of earlier stages are done. Every task is in exactly one state at any time (waiting -> ready ->
running -> done), which the conservation test checks after every cycle of an episode.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Literal

import numpy as np

from fatigue_auction.allocators.agents import JOINT, AgentKind
from fatigue_auction.twin.scenario import Scenario, require


@dataclass(frozen=True)
class TaskType:
    stage: int
    human_station: str  # human station where the human does it; "" if the human may not
    robot_station: str  # robot pose where the robot does it; "" if the robot may not
    baseline: Literal["human", "robot", "joint"]
    human_s: float
    robot_s: float
    loads: dict[str, list[float]]
    # With Poisson arrivals (workflow.arrivals): the mean seconds between two tasks of this type arriving at
    # nominal demand (0: none arrive on their own).
    mean_interarrival_s: float = 0.0
    # Whether a human and a robot may do it together (the collaborative mode: the human at its station, the
    # robot at its pose; workflow.joint_load_factor and joint_time_factor say how much lighter and faster).
    joint: bool = False

    def __post_init__(self) -> None:
        require(self.stage >= 0, "stage", "must be >= 0")
        require(self.mean_interarrival_s >= 0, "mean_interarrival_s", "must be >= 0")
        require(
            bool(self.human_station or self.robot_station),
            "human_station",
            "a task needs a human_station, a robot_station or both",
        )
        require(
            not self.joint or bool(self.human_station and self.robot_station),
            "joint",
            "a task done jointly needs both a human_station and a robot_station",
        )
        if self.baseline == JOINT:
            require(self.joint, "baseline", "'joint' needs joint = true")
        else:
            require(
                self.can(self.baseline),
                "baseline",
                f"'{self.baseline}' may not do this task (its {self.baseline}_station is empty)",
            )
        for kind in AgentKind:
            mean = getattr(self, f"{kind}_s")
            if self.can(kind):
                require(mean > 0, f"{kind}_s", f"must be > 0 for a task the {kind} may do")
            else:
                require(mean >= 0, f"{kind}_s", "must be >= 0")
        for region, tl in self.loads.items():
            require(len(tl) == 3, f"loads.{region}", "needs one target load per complexity 0, 1, 2")
            require(all(0.0 <= x <= 1.0 for x in tl), f"loads.{region}", "target loads must lie in [0, 1]")

    def can(self, agent: AgentKind | str) -> bool:
        return bool(self.human_station if agent == AgentKind.HUMAN else self.robot_station)

    def station(self, agent: AgentKind | str) -> str:
        return self.human_station if agent == AgentKind.HUMAN else self.robot_station

    def loads_at(self, complexity: int) -> dict[str, float]:
        """The target load per body region of a task of this type with ``complexity`` (0, 1 or 2)."""
        return {region: tl[complexity] for region, tl in self.loads.items()}


@dataclass(frozen=True)
class WorkflowConfig:
    takt_s: float
    max_products_in_flow: int
    duration_sd_fraction: float
    complexity_weights: list[float]
    fatigue_slowdown: float
    skill_speedup: float
    # The collaborative mode (a task type's joint = true): the human's loads and work time there, as factors.
    joint_load_factor: float
    joint_time_factor: float
    tasks: dict[str, TaskType]
    # "takt": a product (one task of every type, in stages) every takt_s; "poisson": each task type with a
    # mean_interarrival_s arrives on its own, as a Poisson process at demand times the nominal rate, as a
    # product of that one task.
    arrivals: Literal["takt", "poisson"] = "takt"
    demand: float = 1.0

    def __post_init__(self) -> None:
        require(self.demand > 0, "demand", "must be > 0")
        if self.arrivals == "poisson":
            require(bool(self.arriving), "arrivals", "poisson arrivals need a task type with mean_interarrival_s > 0")
        require(self.takt_s > 0, "takt_s", "must be > 0")
        require(self.max_products_in_flow >= 1, "max_products_in_flow", "must be >= 1")
        require(0 <= self.duration_sd_fraction < 1, "duration_sd_fraction", "must be in [0, 1)")
        w = self.complexity_weights
        require(
            len(w) == 3 and all(x >= 0 for x in w) and sum(w) > 0,
            "complexity_weights",
            "needs three non-negative weights for c = 0, 1, 2",
        )
        require(self.fatigue_slowdown >= 0, "fatigue_slowdown", "must be >= 0")
        require(0 <= self.skill_speedup < 1, "skill_speedup", "must be in [0, 1)")
        require(0 < self.joint_load_factor <= 1, "joint_load_factor", "must be in (0, 1]")
        require(0 < self.joint_time_factor <= 1, "joint_time_factor", "must be in (0, 1]")
        require(len(self.tasks) > 0, "tasks", "needs at least one task type")

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> WorkflowConfig:
        return scenario.section("workflow", cls)

    @property
    def one_task_per_product(self) -> bool:
        """Whether every product is a single task (Poisson arrivals: each arrival is a product of its one task), so
        that a product is done exactly when its task is and product counts and rates are the task ones."""
        return self.arrivals == "poisson"

    @property
    def arriving(self) -> list[str]:
        """The task types that arrive on their own with Poisson arrivals."""
        return [n for n in self.type_names if self.tasks[n].mean_interarrival_s > 0]

    def flow_time_s(self) -> float:
        """The shortest time a product's flow could take: its stages one after another, each as long as its
        longest task done by the faster eligible agent at nominal work time (travel and waiting left out),
        so no product can be finished sooner after it enters the cell. With Poisson arrivals a product is
        one task: the shortest of the arriving types'."""

        def fastest(task: TaskType) -> float:
            return min(([task.human_s] if task.human_station else []) + ([task.robot_s] if task.robot_station else []))

        if self.arrivals == "poisson":
            return float(min(fastest(self.tasks[n]) for n in self.arriving))
        stages: dict[int, float] = {}
        for task in self.tasks.values():
            stages[task.stage] = max(stages.get(task.stage, 0.0), fastest(task))
        return float(sum(stages.values()))

    @property
    def type_names(self) -> list[str]:
        # Stage first, then name: the order of a product's tasks and of the task-type index.
        return sorted(self.tasks, key=lambda n: (self.tasks[n].stage, n))

    @property
    def regions(self) -> list[str]:
        """Body regions any task loads, in a fixed order (one fatigue FMU instance each)."""
        return sorted({r for t in self.tasks.values() for r in t.loads})

    def human_duration(self, drawn_s: float, fatigue: float, skill: int) -> float:
        """Human work time: slower when tired, faster when skilled (skill l in {0, 1, 2})."""
        return drawn_s * (1.0 + self.fatigue_slowdown * fatigue) * (1.0 - self.skill_speedup * skill / 2.0)

    def joint_loads(self, loads: Mapping[str, float]) -> dict[str, float]:
        """A task's loads on the human in the collaborative mode (lighter by ``joint_load_factor``)."""
        return {region: v * self.joint_load_factor for region, v in loads.items()}


class State(IntEnum):
    WAITING = 0
    READY = 1
    RUNNING = 2
    DONE = 3


@dataclass
class Task:
    id: int
    product: int
    type: str
    stage: int
    complexity: int
    human_s: float  # drawn work time at the station for the human (before fatigue and skill)
    robot_s: float  # drawn work time at the station for the robot (travel is added by the cell)
    released_t: float
    state: State = State.WAITING
    ready_t: float = math.nan
    agent: str = ""  # agent id once started ("human0", "robot0")
    start_t: float = math.nan
    done_t: float = math.nan


@dataclass
class Workflow:
    """Products, tasks and their states for one episode; deterministic given the generator."""

    config: WorkflowConfig
    rng: np.random.Generator
    tasks: list[Task] = field(default_factory=list)
    products_released: int = 0
    products_done: int = 0
    _next_release_t: float = 0.0
    _open_tasks: dict[int, list[int]] = field(default_factory=dict)  # product -> its unfinished task ids
    _closed_tasks: int = 0  # tasks of finished products (all done): counts() need not look at them again
    _pending: list[int] | None = None  # pending() until the next state change (asked several times a cycle)
    revision: int = 0  # state changes so far: a check of the tasks' states need not run again until it moves
    _next_arrival: dict[str, float] = field(default_factory=dict)  # Poisson arrivals: per type, the next one

    def __post_init__(self) -> None:
        if self.config.arrivals == "poisson":  # the first arrival of every type, drawn in type order
            for name in self.config.arriving:
                self._next_arrival[name] = self._interarrival(name)

    def _interarrival(self, name: str) -> float:
        return float(self.rng.exponential(self.config.tasks[name].mean_interarrival_s / self.config.demand))

    def release_due(self, t: float) -> list[int]:
        """Release the products whose arrival time has come (and that fit the WIP cap); their ready tasks."""
        ready: list[int] = []
        poisson = self.config.arrivals == "poisson"
        while self._next_due() <= t + 1e-9 and len(self._open_tasks) < self.config.max_products_in_flow:
            if poisson:  # the earliest arrival (ties: type order), then that type's next one
                name = min(self._next_arrival, key=self._next_arrival.__getitem__)
                ready += self._release_product(t, (name,))
                self._next_arrival[name] += self._interarrival(name)
            else:
                ready += self._release_product(t)
                self._next_release_t += self.config.takt_s
        # A product blocked by the WIP cap waits at the door and enters as soon as a place frees.
        return ready

    def _next_due(self) -> float:
        """When the next product arrives."""
        return min(self._next_arrival.values()) if self.config.arrivals == "poisson" else self._next_release_t

    def first_release_cycle(self, first: int, last: int, h: float) -> int:
        """The first cycle from ``first`` on (at most ``last``) whose start ``cycle * h`` would release a
        product, if no task changes state before: ``last`` while the WIP cap holds the next one back."""
        if len(self._open_tasks) >= self.config.max_products_in_flow:
            return last
        due = self._next_due()
        cycle = max(first, min(last, math.floor((due - 1e-9) / h)))  # near it; the test itself decides
        while cycle > first and due <= (cycle - 1) * h + 1e-9:
            cycle -= 1
        while cycle < last and not due <= cycle * h + 1e-9:
            cycle += 1
        return cycle

    def _release_product(self, t: float, names: Sequence[str] | None = None) -> list[int]:
        """A new product of one task of each type in ``names`` (default: every type); its tasks that are ready."""
        cfg = self.config
        product = self.products_released
        self.products_released += 1
        weights = np.asarray(cfg.complexity_weights, float)
        ids = []
        for name in names or cfg.type_names:
            tt = cfg.tasks[name]
            ids.append(len(self.tasks))
            self.tasks.append(
                Task(
                    id=len(self.tasks),
                    product=product,
                    type=name,
                    stage=tt.stage,
                    complexity=int(self.rng.choice(3, p=weights / weights.sum())),
                    human_s=self._draw(tt.human_s),
                    robot_s=self._draw(tt.robot_s),
                    released_t=t,
                )
            )
        self._open_tasks[product] = ids
        self.revision += 1
        return self._promote(product, t)

    def _draw(self, mean: float) -> float:
        # N(mu, (sd mu)^2), kept above a fifth of the mean so no task takes zero or negative time.
        if mean <= 0:
            return 0.0
        return float(max(0.2 * mean, self.rng.normal(mean, self.config.duration_sd_fraction * mean)))

    def _promote(self, product: int, t: float) -> list[int]:
        """Mark ready the waiting tasks of ``product`` whose earlier stages are all done."""
        open_ids = self._open_tasks.get(product, [])
        unfinished_stages = [self.tasks[i].stage for i in open_ids if self.tasks[i].state != State.DONE]
        if not unfinished_stages:
            return []
        first = min(unfinished_stages)
        newly = []
        for i in open_ids:
            task = self.tasks[i]
            if task.state == State.WAITING and task.stage == first:
                task.state = State.READY
                task.ready_t = t
                newly.append(i)
        if newly:
            self._pending = None
        return newly

    def pending(self) -> list[int]:
        """Ready tasks not yet started: what an auction allocates."""
        if self._pending is None:
            self._pending = [i for ids in self._open_tasks.values() for i in ids if self.tasks[i].state == State.READY]
        return list(self._pending)

    def start(self, task_id: int, agent: str, t: float) -> Task:
        task = self.tasks[task_id]
        if task.state != State.READY:
            raise RuntimeError(f"task {task_id} started by {agent} while {task.state.name}")
        task.state, task.agent, task.start_t = State.RUNNING, agent, t
        self._pending = None
        self.revision += 1
        return task

    def finish(self, task_id: int, t: float) -> list[int]:
        """Complete a running task; returns the tasks that became ready."""
        task = self.tasks[task_id]
        if task.state != State.RUNNING:
            raise RuntimeError(f"task {task_id} finished while {task.state.name}")
        task.state, task.done_t = State.DONE, t
        self.revision += 1
        newly = self._promote(task.product, t)
        if all(self.tasks[i].state == State.DONE for i in self._open_tasks[task.product]):
            self._closed_tasks += len(self._open_tasks.pop(task.product))
            self.products_done += 1
        return newly

    def counts(self) -> dict[State, int]:
        """Tasks per state, counted afresh (the conservation check's independent tally)."""
        out = [0] * len(State)
        out[State.DONE] = self._closed_tasks
        tasks = self.tasks
        for ids in self._open_tasks.values():
            for i in ids:
                out[tasks[i].state] += 1
        return dict(zip(State, out, strict=True))
