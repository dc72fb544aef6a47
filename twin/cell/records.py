"""What goes into the cell and what comes out: commands, plans, statuses and observations.

Plain frozen records of floats, strings and tuples; nothing here imports PyBullet or the simulator wrapper,
so a master, a logger or a test can build and read them without a physics client.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TypeVar

from fatigue_auction.twin.cycle_class import CycleClass
from fatigue_auction.twin.layout import Vec3


@dataclass(frozen=True)
class RobotCommand:
    """Go to ``station`` (a robot operation: pick, place, fasten), then work there for ``dwell_s``."""

    station: str
    dwell_s: float


@dataclass(frozen=True)
class HumanCommand:
    """Walk to ``station`` (a human role), then work there for ``dwell_s``, reaching if ``reach``."""

    station: str
    dwell_s: float
    reach: bool = True


@dataclass(frozen=True)
class PflPair:
    """A robot in power and force limiting with ``human``, its joint task's partner in the work phase: the
    partner is left out of the robot's speed and separation monitoring, the robot's speed is capped at
    ``v_max`` (m/s), and contact between the two at or below it is intended."""

    human: int
    v_max: float


@dataclass(frozen=True)
class RobotPlan:
    """Time and energy of a robot task: travel (at ``speed_fraction`` of the joint limits) plus dwell."""

    station: str
    start: str
    travel_s: float
    dwell_s: float
    duration_s: float
    travel_energy_j: float  # inverse dynamics, integral of sum |tau * qdot|
    energy_j: float  # travel energy + standby power over the whole duration


@dataclass(frozen=True)
class RobotStatus:
    """One robot at the end of a step, and what happened to it during the step."""

    station: str  # current target (or the station it is at)
    active: bool  # moving or working at some point of the step
    moving: bool  # the trajectory advanced during the step
    done: bool  # its command finished during the step
    speed_scale: float  # speed factor during the step (1 = as planned)
    energy_j: float  # energy drawn this step (motion + standby)
    tool: Vec3  # tool0 position
    min_distance: float  # m, to the nearest human, minimum over the measured sub-steps; <= 0 is contact
    closest_human: int  # index of that human
    protective_distance: float  # S_p at this robot's (scaled) peak speed
    stop_distance: float  # max(S_p, the study's fixed zone)
    slowdown_distance: float  # where slowing starts, for the human that limited the speed
    cycle_class: CycleClass  # this robot's verdict against all humans
    ssm_distance: float  # m, min_distance over the humans under speed and separation monitoring (inf: none)
    pfl_distance: float  # m, to its power-and-force-limiting partner (inf: none this step)
    speed: float  # m/s, its fastest point's speed bound during the step (scaled peak; 0 unless travelling)
    pfl_v_max: float  # m/s, its PFL speed cap (inf: not in PFL)


@dataclass(frozen=True)
class HumanStatus:
    """One human at the end of a step."""

    station: str | None  # target while walking, station while working or idle there
    walking: bool
    working: bool
    done: bool  # its command finished during the step
    position: Vec3  # pelvis position


@dataclass(frozen=True)
class CellObservation:
    """The cell at the end of a step, and what happened during it.

    ``robots[i]`` and ``humans[j]`` hold every agent's status; the other fields are cell-wide: the worst
    over all robot-human pairs (``min_distance``, ``closest_*``, ``protective_distance``,
    ``cycle_class``) or the sum over the robots (``robot_energy_j``).
    """

    time_s: float
    min_distance: float  # m, minimum over all pairs and the measured sub-steps; <= 0 is contact
    closest_region: str  # ISO/TS 15066 body region of the closest human point
    closest_human_link: str
    closest_robot_link: str
    protective_distance: float  # the largest S_p of ISO/TS 15066 over the robots' (scaled) peak speeds
    cycle_class: CycleClass  # the most severe robot's verdict
    ssm_distance: float  # m, the smallest distance of a pair under speed and separation monitoring (inf: none)
    pfl_distance: float  # m, the smallest distance of a robot to its PFL partner (inf: no PFL pair)
    pfl_speed: float  # m/s, that robot's speed bound in the step (0: no PFL pair)
    pfl_v_max: float  # m/s, that robot's PFL cap (inf: no PFL pair)
    robot_energy_j: float  # energy all robots drew this step (motion + standby)
    substeps_measured: int  # exact (instant, robot-human pair) measurements made
    robots: tuple[RobotStatus, ...]
    humans: tuple[HumanStatus, ...]


R = TypeVar("R")  # one of the records

OBSERVED = tuple(f.name for f in fields(CellObservation))  # (its fields in order; time_s first)


def record(cls: type[R], **values: object) -> R:
    """``cls(**values)`` for one of the frozen records above (every field given; no __post_init__), filled in
    one step: a frozen dataclass's __init__ sets its fields one by one through object.__setattr__, which
    costs microseconds a cycle for an observation's fields."""
    out = object.__new__(cls)
    out.__dict__.update(values)
    return out
