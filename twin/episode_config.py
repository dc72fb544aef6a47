"""The episode's scenario sections ([episode], [agents], [human], [oracle]) as checked dataclasses, and the
per-run choices that are not part of a scenario (:class:`EpisodeOptions`, the command line's). Light to
import: the campaign driver and the scenario check read them without loading the master."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.methods import check_method
from fatigue_auction.twin.scenario import ScenarioError, require
from fatigue_auction.twin.spread import ParameterSpread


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
    # Per-person fatigue parameters drawn around the nominal ones (twin/spread.py); cv 0: the nominal ones.
    parameter_spread: ParameterSpread = field(default_factory=ParameterSpread)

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
    # A campaign's plugged allocators, label -> module:function (allocators/plugged.py): an episode's method
    # names one by its label, as the results do.
    allocators: Mapping[str, str] | None = None

    def __post_init__(self) -> None:
        check_method(self.method, self.allocators)
        if self.oracle not in ("highs", "cvxpy", "off"):
            raise ValueError(f"oracle must be highs, cvxpy or off, got {self.oracle!r}")
        if self.engine not in (None, "step", "event"):
            raise ValueError(f"engine must be step or event, got {self.engine!r}")
        if self.fmi_interface not in (None, "cs", "me"):
            raise ValueError(f"fmi_interface must be cs or me, got {self.fmi_interface!r}")
        if not self.gui_speed > 0:  # (NaN too)
            raise ValueError(f"gui_speed must be > 0 (or inf: as fast as possible), got {self.gui_speed!r}")
