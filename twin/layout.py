"""The cell layout as data: where the robot, the conveyor, the fixtures and the stations are.

Everything here comes from the ``[cell]`` section of a scenario (``twin/scenarios/paper.toml`` for the
defaults), so an integrator moves a station by editing TOML, not code. Pure data and geometry: no PyBullet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import pairwise

from fatigue_auction.twin.scenario import Scenario, ScenarioError, load_scenario, require

# The six human roles of the study's workflow and the robot's operations, each with its own station.
HOME = "home"  # the robot's start pose (robot_home_deg), usable as a start station
ROLES = (
    "material_delivery",
    "tray_loading",
    "part_transfer",
    "hmi_supervision",
    "quality_inspection",
    "packaging",
)
ROBOT_OPERATIONS = ("pick", "place", "fasten")  # at least these; more robot poses may be listed

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class HumanBody:
    """Proportions of the human avatar (joint-to-joint lengths, m) and how it moves."""

    pelvis_height: float
    hip_width: float
    thigh: float
    shank: float
    ankle_height: float
    waist_above_pelvis: float
    shoulder_above_waist: float
    shoulder_width: float
    neck_above_waist: float
    upper_arm: float
    forearm: float
    hand: float
    walking_speed: float  # from human.walk_speed_m_s
    stride: float
    reach_blend_s: float

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            require(value > 0, name, f"must be > 0, got {value}")
        legs = self.thigh + self.shank + self.ankle_height
        require(
            abs(legs - self.pelvis_height) < 0.1,
            "pelvis_height",
            f"must be within 0.1 m of thigh + shank + ankle_height ({legs:.3f} m)",
        )


@dataclass(frozen=True)
class HumanStation:
    """Where the human stands, the aisle point paths pass through, and the point the right hand reaches."""

    stand: Vec2
    approach: Vec2
    reach: Vec3

    @property
    def facing(self) -> float:
        """Heading (rad, about z) from the standing point towards the work."""
        return math.atan2(self.reach[1] - self.stand[1], self.reach[0] - self.stand[0])


@dataclass(frozen=True)
class RobotStation:
    """The robot's tool0 point for an operation (tool pointing down)."""

    tool: Vec3


@dataclass(frozen=True)
class CellLayout:
    """The whole ``[cell]`` section, with the number of agents from ``[agents]``.

    ``robot_bases`` and ``human_starts`` list one entry per robot and per human; a list may be longer
    than the scenario's agent count (a layout with room for more agents), and the first ones are used.
    """

    robot_bases: tuple[Vec3, ...]
    robot_home_deg: tuple[float, float, float, float, float, float]
    speed_fraction: float
    standby_power_w: float
    energy_sample_hz: float
    human_starts: tuple[str, ...]
    pedestal_size: Vec3
    conveyor_center: Vec3
    conveyor_size: Vec3
    fixture_center: Vec3
    fixture_size: Vec3
    hmi_center: Vec3
    hmi_size: Vec3
    human_body: HumanBody
    stations: dict[str, HumanStation] = field(default_factory=dict)
    robot_stations: dict[str, RobotStation] = field(default_factory=dict)
    # Joint work's shared workspace: per human station, the robot pose (a robot station) at which the robot
    # presents its tool to the human working there, a hand-over point at least handover_clearance_m clear of
    # the human (measured by the cell) and at most handover_reach_m from the station's work point.
    handovers: dict[str, str] = field(default_factory=dict)
    handover_clearance_m: float = 0.05
    handover_reach_m: float = 0.35
    robots: int = 1  # agents.robots
    humans: int = 1  # agents.humans

    def __post_init__(self) -> None:
        require(0 < self.speed_fraction <= 1, "speed_fraction", f"must be in (0, 1], got {self.speed_fraction}")
        require(self.standby_power_w >= 0, "standby_power_w", "must be >= 0")
        require(self.energy_sample_hz >= 10, "energy_sample_hz", "must be >= 10")
        for name in ("pedestal_size", "conveyor_size", "fixture_size", "hmi_size"):
            require(min(getattr(self, name)) > 0, name, "every extent must be > 0")
        for role in ROLES:
            require(role in self.stations, f"stations.{role}", "missing")
        for op in ROBOT_OPERATIONS:
            require(op in self.robot_stations, f"robot_stations.{op}", "missing")
        require(
            len(self.robot_bases) >= self.robots,
            "robot_bases",
            f"lists {len(self.robot_bases)} base(s) but agents.robots = {self.robots} needs one per robot",
        )
        require(
            len(self.human_starts) >= self.humans,
            "human_starts",
            f"lists {len(self.human_starts)} station(s) but agents.humans = {self.humans} needs one per human",
        )
        px, py, _ = self.pedestal_size
        bases = self.robot_bases[: self.robots]
        for i, a in enumerate(bases):
            for k, b in enumerate(bases[:i]):
                require(
                    abs(a[0] - b[0]) >= px or abs(a[1] - b[1]) >= py,
                    f"robot_bases[{i}]",
                    f"pedestal overlaps robot_bases[{k}]'s (pedestal_size {px} x {py} m)",
                )
        starts = self.human_starts[: self.humans]
        for j, start in enumerate(starts):
            require(start in self.stations, f"human_starts[{j}]", f"must name a human station, got '{start}'")
            require(
                start not in starts[:j],
                f"human_starts[{j}]",
                f"'{start}' is human {starts.index(start)}'s start too: two bodies in one place",
            )
        require(HOME not in self.robot_stations, f"robot_stations.{HOME}", "is the robot's start pose, reserved")
        require(self.handover_clearance_m > 0, "handover_clearance_m", "must be > 0")
        require(
            self.handover_reach_m > self.handover_clearance_m,
            "handover_reach_m",
            "must be > handover_clearance_m (a hand-over point both clear of the hand and within its reach)",
        )
        for station, pose in self.handovers.items():
            require(station in self.stations, f"handovers.{station}", "must name a human station")
            require(pose in self.robot_stations, f"handovers.{station}", f"must name a robot station, got '{pose}'")
            gap = math.dist(self.robot_stations[pose].tool, self.stations[station].reach)
            require(
                gap <= self.handover_reach_m,
                f"handovers.{station}",
                f"'{pose}' is {gap:.3f} m from the station's work point, beyond handover_reach_m "
                f"({self.handover_reach_m} m): no shared workspace",
            )

    @classmethod
    def from_scenario(cls, scenario: Scenario | None = None) -> CellLayout:
        """The ``[cell]`` section, with the human's walking speed from ``human.walk_speed_m_s`` and the
        number of robots and humans from ``agents.robots`` and ``agents.humans``."""
        scenario = scenario or load_scenario()
        speed = scenario.data.get("human", {}).get("walk_speed_m_s")
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 < speed <= 2.0:
            raise ScenarioError(
                f"{scenario.source}: human.walk_speed_m_s: must be a number in (0, 2] m/s, got {speed!r}"
            )
        counts = {}
        for key in ("robots", "humans"):
            n = scenario.data.get("agents", {}).get(key)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ScenarioError(f"{scenario.source}: agents.{key}: the robot cell needs an integer >= 1, got {n!r}")
            counts[key] = n
        section = dict(scenario.data.get("cell", {}))
        section["human_body"] = {**section.get("human_body", {}), "walking_speed": float(speed)}
        section |= counts
        return Scenario({**scenario.data, "cell": section}, scenario.source).section("cell", cls)

    def obstacles(self) -> dict[str, tuple[Vec3, Vec3]]:
        """Static boxes by name: (centre, full size); one pedestal per robot ("pedestal", "pedestal1", ...)."""
        pedestals = {}
        for i, (bx, by, bz) in enumerate(self.robot_bases[: self.robots]):
            pedestals[agent_name("pedestal", i)] = ((bx, by, bz - self.pedestal_size[2] / 2), self.pedestal_size)
        return pedestals | {
            "conveyor": (self.conveyor_center, self.conveyor_size),
            "fixture": (self.fixture_center, self.fixture_size),
            "hmi": (self.hmi_center, self.hmi_size),
        }

    def station(self, name: str) -> HumanStation:
        try:
            return self.stations[name]
        except KeyError:
            raise KeyError(f"unknown human station '{name}' (known: {', '.join(self.stations)})") from None

    def handover(self, human_station: str) -> str:
        """The robot pose of joint work with a human at ``human_station`` (its hand-over point)."""
        try:
            return self.handovers[human_station]
        except KeyError:
            known = ", ".join(self.handovers) or "none"
            raise KeyError(
                f"no hand-over point for joint work at human station '{human_station}' in cell.handovers "
                f"(known: {known})"
            ) from None

    def robot_station(self, name: str) -> RobotStation:
        try:
            return self.robot_stations[name]
        except KeyError:
            known = ", ".join(self.robot_stations)
            raise KeyError(f"unknown robot station '{name}' (known: {known})") from None

    def walking_path(self, start: Vec2, to: str, start_station: str | None = None) -> list[Vec2]:
        """Polyline from ``start`` to station ``to``: out to the aisle, along it, in to the stand point.

        ``start_station`` is the station the human is standing at (None while in the aisle).
        """
        target = self.station(to)
        path: list[Vec2] = [(start[0], start[1])]
        if start_station != to:
            if start_station is not None:
                path.append(self.station(start_station).approach)
            path.append(target.approach)
        path.append(target.stand)
        # Drop repeated points: zero-length segments carry no heading.
        out = [path[0]]
        for p in path[1:]:
            if math.dist(p, out[-1]) > 1e-9:
                out.append(p)
        return out


def agent_name(kind: str, index: int) -> str:
    """Body names: agent 0 keeps the single-agent cell's name ("robot"), the others are numbered ("robot1")."""
    return kind if index == 0 else f"{kind}{index}"


def path_length(path: list[Vec2]) -> float:
    return sum(math.dist(a, b) for a, b in pairwise(path))
