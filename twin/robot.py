"""The FANUC LR Mate 200iD/7L: its URDF, inverse kinematics to station points, and timed, costed motions.

Motions are joint-space quintic (minimum-jerk) blends between two configurations, time-scaled so that no
joint exceeds ``speed_fraction`` of its speed limit (0.5 in the study). The energy of a motion is the
integral of sum_i |tau_i * qdot_i| along it, with the torques from PyBullet's inverse dynamics (gravity,
inertia, Coriolis); the controller's standby draw is added by whoever knows how long the robot is powered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fatigue_auction.twin.layout import HOME
from fatigue_auction.twin.sim import Simulator, Vec3

URDF = Path(__file__).with_name("assets") / "lrmate200id7l.urdf"
BODY = "robot"
# Peak of d/dtau of the quintic blend 10 tau^3 - 15 tau^4 + 6 tau^5 (at tau = 1/2).
QUINTIC_PEAK = 1.875
TOOL_DOWN = (1.0, 0.0, 0.0, 0.0)  # tool0 z axis along world -z
IK_TOLERANCE_M = 1e-4
_MOTIONS: dict[tuple, Motion] = {}  # (arm, q0, q1) -> its move, for the process (see Robot.plan)
_MOTIONS_KEPT = 4096


@dataclass(frozen=True)
class Motion:
    """A timed joint-space move from ``q0`` to ``q1`` and what it costs."""

    q0: np.ndarray
    q1: np.ndarray
    duration_s: float
    energy_j: float  # mechanical, inverse dynamics; no standby
    peak_speed: float  # fastest point of the arm (link origins, tool0), m/s
    sample_t: np.ndarray  # times of the energy samples
    sample_energy: np.ndarray  # cumulative energy at those times
    dq: np.ndarray = field(init=False, repr=False, compare=False)  # q1 - q0, once

    def __post_init__(self) -> None:
        object.__setattr__(self, "dq", self.q1 - self.q0)

    def position(self, t: float) -> np.ndarray:
        if self.duration_s <= 0.0 or t >= self.duration_s:
            return self.q1
        if t <= 0.0:
            return self.q0
        tau = t / self.duration_s
        s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        return self.q0 + self.dq * s

    def energy_until(self, t: float) -> float:
        if self.duration_s <= 0.0:
            return 0.0
        return float(np.interp(t, self.sample_t, self.sample_energy))


@dataclass(frozen=True)
class IKSolution:
    """The best joint angles found for a tool0 target, and how far they miss it."""

    q: np.ndarray
    error_m: float  # tool0 distance from the target
    outside: tuple[str, ...]  # joints beyond their limits

    @property
    def problem(self) -> str | None:
        """Why the target is not reachable, e.g. "out of reach (best tool0 error 12.3 mm)"; None if it is."""
        if self.error_m >= IK_TOLERANCE_M:
            return f"out of reach (best tool0 error {self.error_m * 1000:.1f} mm)"
        if self.outside:
            return f"beyond the joint limits of {', '.join(self.outside)}"
        return None


class Robot:
    """The arm in the simulator: joint data from the URDF, poses, IK and motion planning.

    ``name`` is the body's name in the simulator (a cell with several arms numbers them).
    """

    def __init__(
        self, sim: Simulator, base: Vec3, speed_fraction: float, energy_sample_hz: float, name: str = BODY
    ) -> None:
        self.sim = sim
        self.name = name
        sim.load_urdf(name, URDF, base)
        joints = sim.joints(name)
        arm = [j for j in joints if j.revolute]
        self.joint_indices = [j.index for j in arm]
        self.joint_names = [j.name for j in arm]
        self.lower = np.array([j.lower for j in arm])
        self.upper = np.array([j.upper for j in arm])
        self.max_velocity = np.array([j.max_velocity for j in arm])
        self.max_effort = np.array([j.max_effort for j in arm])
        self.link_names = {j.index: j.link_name for j in joints}
        self.link_names[-1] = "base_link"
        self.tool_link = next(j.index for j in joints if j.link_name == "tool0")
        # Links with a collision shape: the base and the six moving links.
        self.collision_links = [-1, *self.joint_indices]
        self.speed_fraction = speed_fraction
        self.energy_sample_hz = energy_sample_hz
        self._speed_points = [*self.joint_indices, self.tool_link]
        self._arm_key = (str(URDF), tuple(map(float, base)), float(speed_fraction), float(energy_sample_hz))

    @property
    def dof(self) -> int:
        return len(self.joint_indices)

    def set_configuration(self, q: np.ndarray) -> None:
        self.sim.set_joints(self.name, self.joint_indices, [[v] for v in q.tolist()])

    def tool_position(self, q: np.ndarray) -> Vec3:
        self.set_configuration(q)
        return self.sim.link_pose(self.name, self.tool_link)[0]

    def ik(self, point: Vec3, seed: np.ndarray) -> IKSolution:
        """Joint angles putting tool0 at ``point`` (world frame) pointing down, searched from ``seed``."""
        q = np.array(seed, dtype=float)
        target = np.asarray(point)
        error = math.inf
        for _ in range(10):  # PyBullet's IK linearises about the current pose: re-seed until it converges
            self.set_configuration(q)
            q = np.array(self.sim.inverse_kinematics(self.name, self.tool_link, point, TOOL_DOWN)[: self.dof])
            error = float(np.linalg.norm(np.asarray(self.tool_position(q)) - target))
            if error < IK_TOLERANCE_M:
                break
        outside = tuple(
            n for n, v, lo, hi in zip(self.joint_names, q, self.lower, self.upper, strict=True) if not lo <= v <= hi
        )
        return IKSolution(q, error, outside)

    def solve_ik(self, point: Vec3, seed: np.ndarray, label: str) -> np.ndarray:
        """Joint angles putting tool0 at ``point`` pointing down, from ``seed``; ValueError if unreachable."""
        solution = self.ik(point, seed)
        if solution.problem:
            raise ValueError(f"robot station '{label}' at {tuple(point)} is {solution.problem}")
        return solution.q

    def plan(self, q0: np.ndarray, q1: np.ndarray) -> Motion:
        """The quintic move q0 -> q1 at ``speed_fraction`` of the joint limits, with its energy.

        A move depends only on the arm (its URDF, base, speed fraction and energy sampling) and the two joint
        vectors, and takes milliseconds of inverse dynamics: moves are kept for the process, so the episodes
        of a campaign worker plan each move once. A kept move's arrays are read-only.
        """
        q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
        key = (self._arm_key, q0.tobytes(), q1.tobytes())
        motion = _MOTIONS.get(key)
        if motion is None:
            if len(_MOTIONS) >= _MOTIONS_KEPT:  # re-targeted moves start anywhere: keep the cache bounded
                _MOTIONS.clear()
            motion = _MOTIONS[key] = self._plan(q0.copy(), q1.copy())
            for a in (motion.q0, motion.q1, motion.dq, motion.sample_t, motion.sample_energy):
                a.flags.writeable = False
        return motion

    def _plan(self, q0: np.ndarray, q1: np.ndarray) -> Motion:
        dq = q1 - q0
        duration = float(np.max(QUINTIC_PEAK * np.abs(dq) / (self.speed_fraction * self.max_velocity)))
        if duration <= 1e-9:
            empty = np.zeros(1)
            return Motion(q0, q1, 0.0, 0.0, 0.0, empty, empty)
        n = max(math.ceil(duration * self.energy_sample_hz), 20) + 1
        t = np.linspace(0.0, duration, n)
        tau = t / duration
        s_d = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
        s_dd = 60 * tau - 180 * tau**2 + 120 * tau**3
        q = q0 + np.outer(tau**3 * (10 - 15 * tau + 6 * tau**2), dq)
        qd = np.outer(s_d / duration, dq)
        qdd = np.outer(s_dd / duration**2, dq)
        power = np.empty(n)
        points = np.empty((n, len(self._speed_points), 3))
        for k in range(n):
            tau_k = np.asarray(self.sim.inverse_dynamics(self.name, q[k], qd[k], qdd[k]))
            power[k] = float(np.sum(np.abs(tau_k * qd[k])))
            self.set_configuration(q[k])
            points[k] = [self.sim.link_pose(self.name, link)[0] for link in self._speed_points]
        energy = np.concatenate(([0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))))
        speeds = np.linalg.norm(np.diff(points, axis=0), axis=2) / np.diff(t)[:, None]
        return Motion(q0, q1, duration, float(energy[-1]), float(speeds.max()), t, energy)


class RobotState:
    """A robot's runtime state in the cell: its joints, the motion it runs and the dwell it works."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = q
        self.station = HOME
        # The stations the arm stands at or moves between: the one it rests or works at, or both ends of a
        # move in progress (every end of a move re-targeted mid-way). What occupies the cell, not a command.
        self._ends: tuple[str, ...] = (HOME,)
        self.motion: Motion | None = None
        self.t = 0.0
        self.dwell_left = 0.0
        self.busy = False
        self._q_at: tuple[Motion | None, float] = (None, 0.0)  # the motion and time ``q`` was computed for
        self._energy_at: tuple[Motion | None, float, float] = (None, 0.0, 0.0)  # see energy_at

    @property
    def travelling(self) -> bool:
        return self.busy and self.motion is not None and self.t < self.motion.duration_s

    @property
    def places(self) -> tuple[str, ...]:
        """Where the arm physically is: the station it stands at, or every end of the move it is on (a move
        held by the separation monitor is still on its way: the arm may stand anywhere between them)."""
        if not self.travelling:
            return (self.station,)
        return self._ends

    def assign(self, motion: Motion, station: str, dwell_s: float) -> None:
        """Run ``motion`` to ``station``, then work there for ``dwell_s``."""
        starts = self._ends if self.travelling else (self.station,)
        self._ends = (*dict.fromkeys((*starts, station)),)
        self.motion, self.t, self.dwell_left, self.busy, self.station = motion, 0.0, dwell_s, True, station

    def energy_at(self, motion: Motion, t: float) -> float:
        """``motion.energy_until(t)``, remembered for the last (motion, t) asked: a step starts where the
        last one ended."""
        if self._energy_at[0] is not motion or self._energy_at[1] != t:
            self._energy_at = (motion, t, motion.energy_until(t))
        return self._energy_at[2]

    def dwell(self, dt: float, n: int) -> bool:
        """``n`` sub-steps of ``dt`` at the station; True if the dwell ended in them: the one timer
        arithmetic of :meth:`step` and of the cell's still steps."""
        left = self.dwell_left
        for _ in range(n):
            left -= dt
            if left <= 1e-12:
                self.busy, self.dwell_left = False, 0.0
                return True
        self.dwell_left = left
        return False

    def step(self, dt: float, scale: float) -> tuple[bool, bool]:
        """Advance ``dt`` seconds at speed factor ``scale``; returns (moved, finished)."""
        if not self.busy:
            return False, False
        moved, motion = False, self.motion
        if motion is not None and self.t < motion.duration_s:  # travelling
            need = (motion.duration_s - self.t) / scale if scale > 0 else math.inf
            if need <= dt:
                self.t, dt = motion.duration_s, dt - need
            else:
                self.t, dt = self.t + dt * scale, 0.0
            moved = scale > 0
            if self._q_at[0] is not motion or self._q_at[1] != self.t:  # stopped (scale 0): q is kept
                self.q, self._q_at = motion.position(self.t), (motion, self.t)
        if motion is None or self.t >= motion.duration_s:  # at the station
            return moved, self.dwell(dt, 1)
        return moved, False
