"""The human avatar: a 22-DoF capsule human, posed kinematically (never stepped dynamically).

Pelvis pose set directly (6 DoF, the base) plus 22 revolute joints: waist 3, neck 1, each arm 4 (shoulder 3,
elbow 1), each leg 5 (hip 3, knee 1, ankle 1); 13 primitives. The body faces +x in its own frame. Walking
follows a polyline at constant speed with a sinusoidal gait; at a station the right arm reaches the work
point through analytic two-link inverse kinematics, leaning the trunk forward when the arm alone is short.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from fatigue_auction.twin.layout import HumanBody, HumanStation, Vec2, Vec3, path_length
from fatigue_auction.twin.sim import LinkSpec, Shape, Simulator

BODY = "human"
_Y_TO_Z = (-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))  # capsule axis along the body's y (the pelvis)
# Segment mass fractions of body mass (Winter, Biomechanics and Motor Control of Human Movement, 4th ed.).
# The avatar is never stepped, so these only make the multibody well formed.
BODY_MASS_KG = 78.0
MASS_FRACTION = {
    "pelvis": 0.142,
    "torso": 0.355,
    "head": 0.081,
    "upper_arm": 0.028,
    "forearm": 0.022,
    "thigh": 0.100,
    "shank": 0.0465,
    "foot": 0.0145,
}
FRAME_MASS = 1e-3
# ISO/TS 15066 Annex A body region of each avatar segment.
REGION = {
    "pelvis": "pelvis",
    "torso": "chest",
    "head": "skull",
    "upper_arm": "upper_arm",
    "forearm": "lower_arm",
    "thigh": "thigh",
    "shank": "lower_leg",
    "foot": "lower_leg",
}
MAX_LEAN = 0.6  # rad of forward trunk flexion the reach solver may use
# Gait amplitudes (rad): hip flexion, knee flexion in swing, ankle, arm swing.
HIP_SWING, KNEE_SWING, ANKLE_SWING, ARM_SWING = 0.35, 0.6, 0.15, 0.3
FOOT_LENGTH = 0.25
# Capsule radii (m): trunk, upper arm, forearm (with hand), thigh, shank.
R_TORSO, R_UPPER_ARM, R_FOREARM, R_THIGH, R_SHANK = 0.13, 0.045, 0.04, 0.07, 0.055

# Joint order (indices into the 22-vector); a compound joint is a chain of revolute axes.
JOINTS = (
    "waist_flex",
    "waist_bend",
    "waist_twist",
    "neck_flex",
    "r_shoulder_flex",
    "r_shoulder_abd",
    "r_shoulder_rot",
    "r_elbow",
    "l_shoulder_flex",
    "l_shoulder_abd",
    "l_shoulder_rot",
    "l_elbow",
    "r_hip_flex",
    "r_hip_abd",
    "r_hip_rot",
    "r_knee",
    "r_ankle",
    "l_hip_flex",
    "l_hip_abd",
    "l_hip_rot",
    "l_knee",
    "l_ankle",
)
J = {name: i for i, name in enumerate(JOINTS)}
# The joints the gait swings (looked up once: a walking human makes a posture per sub-step).
_R_HIP, _L_HIP, _R_KNEE, _L_KNEE, _R_ANKLE, _L_ANKLE, _R_SHOULDER, _L_SHOULDER = (
    J[name]
    for name in (
        "r_hip_flex",
        "l_hip_flex",
        "r_knee",
        "l_knee",
        "r_ankle",
        "l_ankle",
        "r_shoulder_flex",
        "l_shoulder_flex",
    )
)


def _standing_joints() -> tuple[float, ...]:
    q = [0.0] * len(JOINTS)
    q[J["r_shoulder_abd"]], q[J["l_shoulder_abd"]] = 0.12, -0.12  # arms clear of the trunk
    q[J["r_elbow"]] = q[J["l_elbow"]] = 0.2
    return tuple(q)


STANDING_JOINTS = _standing_joints()


def _quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def body_links(b: HumanBody) -> tuple[Shape, list[LinkSpec], dict[int, str]]:
    """The pelvis shape, the 22 links, and the segment name of every link that has a shape (-1: pelvis)."""
    m = {k: v * BODY_MASS_KG for k, v in MASS_FRACTION.items()}
    pelvis = Shape("capsule", radius=0.11, length=max(b.hip_width + 0.04 - 0.22, 0.02), orientation=_Y_TO_Z)
    torso_len = b.shoulder_above_waist
    links: list[LinkSpec] = []
    segments: dict[int, str] = {-1: "pelvis"}

    def add(
        name: str, parent: int, origin: Vec3, axis: Vec3, shape: Shape | None, mass: float, segment: str | None = None
    ) -> int:
        links.append(LinkSpec(name, parent, origin, axis, shape, mass))
        if segment:
            segments[len(links) - 1] = segment
        return len(links) - 1

    w1 = add("waist_flex", -1, (0, 0, b.waist_above_pelvis), (0, 1, 0), None, FRAME_MASS)
    w2 = add("waist_bend", w1, (0, 0, 0), (1, 0, 0), None, FRAME_MASS)
    torso = add(
        "torso",
        w2,
        (0, 0, 0),
        (0, 0, 1),
        Shape("capsule", radius=R_TORSO, length=torso_len - R_TORSO, offset=(0, 0, torso_len / 2)),
        m["torso"],
        "torso",
    )
    add(
        "head",
        torso,
        (0, 0, b.neck_above_waist),
        (0, 1, 0),
        Shape("sphere", radius=0.11, offset=(0, 0, 0.13)),
        m["head"],
        "head",
    )
    for side, sign in (("r", -1.0), ("l", 1.0)):
        s1 = add(
            f"{side}_shoulder_flex",
            torso,
            (0, sign * b.shoulder_width / 2, b.shoulder_above_waist),
            (0, -1, 0),
            None,
            FRAME_MASS,
        )
        s2 = add(f"{side}_shoulder_abd", s1, (0, 0, 0), (1, 0, 0), None, FRAME_MASS)
        upper = add(
            f"{side}_upper_arm",
            s2,
            (0, 0, 0),
            (0, 0, 1),
            Shape("capsule", radius=R_UPPER_ARM, length=b.upper_arm, offset=(0, 0, -b.upper_arm / 2)),
            m["upper_arm"],
            "upper_arm",
        )
        reach = b.forearm + b.hand
        add(
            f"{side}_forearm",
            upper,
            (0, 0, -b.upper_arm),
            (0, -1, 0),
            Shape("capsule", radius=R_FOREARM, length=reach, offset=(0, 0, -reach / 2)),
            m["forearm"],
            "forearm",
        )
    for side, sign in (("r", -1.0), ("l", 1.0)):
        h1 = add(f"{side}_hip_flex", -1, (0, sign * b.hip_width / 2, -0.05), (0, -1, 0), None, FRAME_MASS)
        h2 = add(f"{side}_hip_abd", h1, (0, 0, 0), (1, 0, 0), None, FRAME_MASS)
        thigh = add(
            f"{side}_thigh",
            h2,
            (0, 0, 0),
            (0, 0, 1),
            Shape("capsule", radius=R_THIGH, length=b.thigh, offset=(0, 0, -b.thigh / 2)),
            m["thigh"],
            "thigh",
        )
        shank = add(
            f"{side}_shank",
            thigh,
            (0, 0, -b.thigh),
            (0, 1, 0),
            Shape("capsule", radius=R_SHANK, length=b.shank, offset=(0, 0, -b.shank / 2)),
            m["shank"],
            "shank",
        )
        foot_h = 0.06
        add(
            f"{side}_foot",
            shank,
            (0, 0, -b.shank),
            (0, 1, 0),
            Shape("box", size=(FOOT_LENGTH, 0.09, foot_h), offset=(0.05, 0, -(b.ankle_height - foot_h / 2))),
            m["foot"],
            "foot",
        )
    return pelvis, links, segments


# Link order from body_links(): the 22 revolute joints in JOINTS order, but the links are built side by side.
def _joint_link_order(links: list[LinkSpec]) -> list[int]:
    by_joint = {"torso": "waist_twist", "head": "neck_flex"}
    for side in "rl":
        by_joint |= {
            f"{side}_upper_arm": f"{side}_shoulder_rot",
            f"{side}_forearm": f"{side}_elbow",
            f"{side}_thigh": f"{side}_hip_rot",
            f"{side}_shank": f"{side}_knee",
            f"{side}_foot": f"{side}_ankle",
        }
    names = [by_joint.get(link.name, link.name) for link in links]
    return [names.index(j) for j in JOINTS]


@dataclass(frozen=True)
class Posture:
    """A full avatar pose: pelvis position and heading, and the 22 joint angles in JOINTS order."""

    pelvis: Vec3
    yaw: float
    joints: tuple[float, ...]


class HumanAvatar:
    """The avatar in the simulator and its posture generators; ``name`` is its body's name in the simulator."""

    def __init__(self, sim: Simulator, body: HumanBody, name: str = BODY) -> None:
        self.sim = sim
        self.body = body
        self.name = name
        base, links, segments = body_links(body)
        sim.add_multibody(name, base, MASS_FRACTION["pelvis"] * BODY_MASS_KG, links, (0.25, 0.45, 0.8, 1))
        self.link_names = {i: link.name for i, link in enumerate(links)} | {-1: "pelvis"}
        self.segments = segments
        self.collision_links = sorted(segments)
        self.forearm_links = {i for i, s in segments.items() if s == "forearm"}
        self.joint_links = _joint_link_order(links)  # link index of each joint in JOINTS order
        self.head_link = next(i for i, s in segments.items() if s == "head")
        self.right_forearm = next(i for i, link in enumerate(links) if link.name == "r_forearm")
        self._reach_cache: dict[tuple, Posture] = {}
        self._standing: tuple[tuple[float, float, float], Posture] | None = None  # (xy, yaw) -> posture
        self._blended: tuple[Posture, Posture, Posture] | None = None  # (a, b, blend(a, b, 1)), the last

    # -- poses ----------------------------------------------------------------------------------------
    def apply(self, posture: Posture, shown: Posture | None = None) -> None:
        """Put the avatar into ``posture``: one base reset and one multi-joint reset, each skipped where
        ``shown`` (the posture the avatar is in now, if known) already has the same values."""
        if shown is None or shown.pelvis != posture.pelvis or shown.yaw != posture.yaw:
            self.sim.set_base_pose(self.name, posture.pelvis, _quat_yaw(posture.yaw))
        if shown is None or shown.joints != posture.joints:
            self.sim.set_joints(self.name, self.joint_links, [[v] for v in posture.joints])

    def standing(self, xy: Vec2, yaw: float) -> Posture:
        # The human mostly stands still: the last standing posture is kept and returned again.
        key = (xy[0], xy[1], yaw)
        if self._standing is None or self._standing[0] != key:
            self._standing = (key, Posture((xy[0], xy[1], self.body.pelvis_height), yaw, STANDING_JOINTS))
        return self._standing[1]

    def walking(self, xy: Vec2, yaw: float, distance: float) -> Posture:
        """Gait at ``distance`` metres walked: legs and arms swing in antiphase, knees flex in swing."""
        phase = 2 * math.pi * distance / self.body.stride
        s, c = math.sin(phase), math.cos(phase)
        q = list(STANDING_JOINTS)
        q[_R_HIP], q[_L_HIP] = HIP_SWING * s, -HIP_SWING * s
        q[_R_KNEE], q[_L_KNEE] = KNEE_SWING * max(0.0, c), KNEE_SWING * max(0.0, -c)
        q[_R_ANKLE], q[_L_ANKLE] = -ANKLE_SWING * s, ANKLE_SWING * s
        q[_R_SHOULDER], q[_L_SHOULDER] = -ARM_SWING * s, ARM_SWING * s
        bob = 0.02 * (1 - math.cos(2 * phase)) / 2
        return Posture((xy[0], xy[1], self.body.pelvis_height - bob), yaw, tuple(q))

    def reaching(self, station: HumanStation) -> Posture:
        """Standing at the station, right hand (palm centre) on the reach point; cached per station."""
        key = (station.stand, station.reach)
        if key not in self._reach_cache:
            self._reach_cache[key] = self._solve_reach(station)
        return self._reach_cache[key]

    def blend(self, a: Posture, b: Posture, w: float) -> Posture:
        """Joint-space interpolation, ``w`` in [0, 1] (pelvis and heading from ``b``)."""
        w = min(max(w, 0.0), 1.0)
        # Held at a full blend (working after the reach), the same two postures come again and again.
        last = self._blended
        if w == 1.0 and last is not None and last[0] is a and last[1] is b:
            return last[2]
        out = Posture(b.pelvis, b.yaw, tuple(x + (y - x) * w for x, y in zip(a.joints, b.joints, strict=True)))
        if w == 1.0:
            self._blended = (a, b, out)
        return out

    def shoulder_position(self, xy: Vec2, yaw: float, lean: float, side: str = "r") -> np.ndarray:
        b = self.body
        sign = -1.0 if side == "r" else 1.0
        waist = np.array([xy[0], xy[1], b.pelvis_height + b.waist_above_pelvis])
        r_trunk = _rot_z(yaw) @ _rot_y(lean)
        return waist + r_trunk @ np.array([0.0, sign * b.shoulder_width / 2, b.shoulder_above_waist])

    def _solve_reach(self, station: HumanStation) -> Posture:
        b = self.body
        l1, l2 = b.upper_arm, b.forearm + b.hand / 2
        yaw = station.facing
        target = np.asarray(station.reach, dtype=float)
        for lean in np.linspace(0.0, MAX_LEAN, 25):
            r_trunk = _rot_z(yaw) @ _rot_y(lean)
            p = r_trunk.T @ (target - self.shoulder_position(station.stand, yaw, lean))
            d = float(np.linalg.norm(p))
            if d > 0.98 * (l1 + l2) or d < abs(l1 - l2) + 0.05:
                continue
            elbow = math.acos((d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2))
            wx, wz = l2 * math.sin(elbow), -(l1 + l2 * math.cos(elbow))  # wrist in the upper-arm frame
            sin_abd = -p[1] / wz
            if abs(sin_abd) > 1.0:
                continue
            abd = math.asin(sin_abd)
            flex = math.atan2(p[2], p[0]) - math.atan2(wz * math.cos(abd), wx)
            q = list(STANDING_JOINTS)
            q[J["waist_flex"]] = float(lean)
            q[J["r_shoulder_flex"]] = math.remainder(flex, 2 * math.pi)  # about -y: the rotation Ry(-flex)
            q[J["r_shoulder_abd"]] = abd
            q[J["r_shoulder_rot"]] = 0.0
            q[J["r_elbow"]] = elbow
            return Posture((station.stand[0], station.stand[1], b.pelvis_height), yaw, tuple(q))
        raise ValueError(
            f"human station with stand {station.stand} cannot reach {station.reach} "
            f"(arm {l1 + l2:.3f} m, trunk lean up to {MAX_LEAN} rad)"
        )

    def hand_position(self) -> Vec3:
        """World position of the right palm centre in the current pose (for checks and rendering)."""
        pos, orn = self.sim.link_pose(self.name, self.right_forearm)
        m = np.array(_matrix(orn))
        return tuple(np.asarray(pos) + m @ np.array([0.0, 0.0, -(self.body.forearm + self.body.hand / 2)]))


def _matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class WalkPath:
    """A polyline walked at constant speed: position and heading at a distance along it."""

    def __init__(self, points: list[Vec2]) -> None:
        self.points: list[Vec2] = [(x, y) for x, y in points]
        self.cumulative = [0.0]
        for a, b in pairwise(self.points):
            self.cumulative.append(self.cumulative[-1] + math.dist(a, b))
        self.length = path_length(self.points)

    def at(self, s: float) -> tuple[Vec2, float]:
        """(x, y) and heading at distance ``s`` (clamped to the path)."""
        if len(self.points) == 1:
            return self.points[0], 0.0
        s = min(max(s, 0.0), self.length)
        i = min(bisect.bisect_right(self.cumulative, s) - 1, len(self.points) - 2)
        (x0, y0), (x1, y1) = self.points[i], self.points[i + 1]
        seg = self.cumulative[i + 1] - self.cumulative[i]
        w = (s - self.cumulative[i]) / seg if seg > 0 else 1.0
        return (x0 + (x1 - x0) * w, y0 + (y1 - y0) * w), math.atan2(y1 - y0, x1 - x0)


class HumanState:
    """A human's runtime state in the cell: where it is, the path it walks and the dwell it works."""

    def __init__(self, station: str, st: HumanStation) -> None:
        self.station = station  # where it is or is going
        self.at_station: str | None = station
        self.xy: Vec2 = st.stand
        self.yaw = st.facing
        self.path: WalkPath | None = None
        self.s = 0.0
        self.odometer = 0.0  # metres ever walked: keeps the gait phase continuous across paths
        self.dwell_left = 0.0
        self.worked = 0.0
        self.reach = False
        self.busy = False

    @property
    def walking(self) -> bool:
        return self.busy and self.path is not None and self.s < self.path.length

    def assign(self, path: WalkPath, station: str, dwell_s: float, reach: bool) -> None:
        """Walk ``path`` to ``station``, then work there for ``dwell_s`` (reaching if ``reach``)."""
        self.path, self.s, self.station, self.at_station = path, 0.0, station, None
        self.dwell_left, self.worked, self.reach, self.busy = dwell_s, 0.0, reach, True
        if path.length == 0.0:
            self.at_station = station

    def work_timers(self, dt: float, n: int) -> tuple[float, float, bool]:
        """(worked, dwell left, finished) after ``n`` sub-steps of ``dt`` at the station, the state left
        alone: the one timer arithmetic of :meth:`step` and of the cell's still steps, which look ahead."""
        worked, left = self.worked, self.dwell_left
        for _ in range(n):
            used = min(dt, left)
            worked += used
            left -= used
            if left <= 1e-12:
                return worked, 0.0, True
        return worked, left, False

    def step(self, dt: float, speed: float, stations: dict[str, HumanStation]) -> bool:
        """Advance ``dt`` seconds; returns True when the command finished."""
        if not self.busy:
            return False
        path = self.path
        if path is not None and self.s < path.length:  # walking
            need = (path.length - self.s) / speed
            ds = min(dt * speed, path.length - self.s)
            self.s += ds
            self.odometer += ds
            dt = max(dt - need, 0.0)
            self.xy, self.yaw = path.at(self.s)
            if self.s < path.length:
                return False
            self.at_station = self.station
            st = stations[self.station]
            self.xy, self.yaw = st.stand, st.facing
        self.worked, self.dwell_left, done = self.work_timers(dt, 1)
        self.busy = not done
        return done


def posture(o: HumanAvatar, hu: HumanState, stations: dict[str, HumanStation], blend_s: float) -> Posture:
    """Human ``o``'s posture in state ``hu``: walking, standing, or blending over ``blend_s`` seconds of work
    into its reach at the station."""
    if hu.walking:
        return o.walking(hu.xy, hu.yaw, hu.odometer)
    standing = o.standing(hu.xy, hu.yaw)
    if hu.busy and hu.reach:
        return o.blend(standing, o.reaching(stations[hu.station]), hu.worked / blend_s)
    return standing
