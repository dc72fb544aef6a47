"""Speed and separation monitoring (ISO/TS 15066, ISO 13855 speeds) and the per-cycle safety verdict.

Pure functions for the protective separation distance, the slow-down distance and the speed scale, plus
:class:`DistanceMonitor`, the exact minimum human-robot distance from closest-point queries on the primitive
shapes. The monitor encloses every link in a capsule, poses the capsules with its own forward kinematics
(numba; no PyBullet call), bounds every link pair from below (capsule distance, exact box-capsule distance
for the boxes; bounding spheres or the next instant's distance less the motion for pairs that cannot be
closest), and queries PyBullet's exact distance, in order of bound, only until no remaining pair can beat
the best one (branch and bound): far-apart links cost nothing and the answer is still the exact minimum
over all pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numba
import numpy as np

from fatigue_auction.twin.cycle_class import CycleClass
from fatigue_auction.twin.scenario import Scenario, load_scenario, require
from fatigue_auction.twin.semaphore import COLOURS as SEMAPHORE  # the colour names the cell accepts
from fatigue_auction.twin.sim import Simulator, Vec3

# Touching within this gap counts as contact: PyBullet's primitive distances are exact to ~1e-7 m, so
# "exactly touching" reads back as a few 1e-8 either side of zero.
CONTACT_TOLERANCE_M = 1e-6
_FAR = 100.0  # query radius for the first exact pair: beyond any cell
# The analytic box-capsule distance is lowered by this much before it serves as a bound: PyBullet's own
# distance for a box is never below it (its boxes have rounded edges) but may round the other way on a face.
BOX_SLACK_M = 1e-9
# Pairs whose cheap bound (bounding spheres, or the next instant's distance less the motion) is this much
# beyond the nearest pair found keep that bound: the exact queries rarely reach them (the best exact distance
# is within a millimetre of the smallest bound unless that is a loose box-box one), so their capsule distance
# need not be computed. Any margin gives the same answers; this one the fewest segment tests and queries.
CULL_M = 0.005


@dataclass(frozen=True)
class SafetyParams:
    """The ``[safety]`` section."""

    monitoring: bool
    reaction_time_s: float
    stop_speeds: list[float]
    stop_times_s: list[float]
    stop_distances_m: list[float]
    intrusion_m: float
    human_uncertainty_m: float
    robot_uncertainty_m: float
    human_speed: float
    human_speed_close: float
    close_range_m: float
    exclusion_zone_m: float
    slowdown_band_m: float
    orange_widening_m: float
    red_widening_m: float
    substeps: int

    def __post_init__(self) -> None:
        for name in ("reaction_time_s", "human_speed", "human_speed_close", "slowdown_band_m"):
            require(getattr(self, name) > 0, name, "must be > 0")
        n = len(self.stop_speeds)
        require(n >= 2, "stop_speeds", "needs at least two points")
        require(self.stop_speeds[0] == 0.0, "stop_speeds", "must start at 0 (the robot at rest)")
        require(all(b > a for a, b in pairwise(self.stop_speeds)), "stop_speeds", "must increase strictly")
        for name in ("stop_times_s", "stop_distances_m"):
            values = getattr(self, name)
            require(len(values) == n, name, f"must have one value per stop_speeds entry ({n})")
            require(
                min(values) >= 0 and all(b >= a for a, b in pairwise(values)),
                name,
                "must be >= 0 and non-decreasing with speed",
            )
        for name in (
            "intrusion_m",
            "human_uncertainty_m",
            "robot_uncertainty_m",
            "close_range_m",
            "exclusion_zone_m",
            "orange_widening_m",
            "red_widening_m",
        ):
            require(getattr(self, name) >= 0, name, "must be >= 0")
        require(
            self.red_widening_m >= self.orange_widening_m,
            "red_widening_m",
            "must be >= orange_widening_m (a redder semaphore never narrows the band)",
        )
        require(1 <= self.substeps <= 100, "substeps", f"must be in 1..100, got {self.substeps}")

    @classmethod
    def from_scenario(cls, scenario: Scenario | None = None) -> SafetyParams:
        return (scenario or load_scenario()).section("safety", cls)


def stopping(robot_speed: float, p: SafetyParams) -> tuple[float, float]:
    """(T_s, B) at ``robot_speed`` from the stop-data table: piecewise linear in the speed, the last segment
    extended beyond the table (a faster robot never stops sooner)."""
    speeds = p.stop_speeds
    i = 1
    while i < len(speeds) - 1 and robot_speed > speeds[i]:
        i += 1
    w = (robot_speed - speeds[i - 1]) / (speeds[i] - speeds[i - 1])  # (both columns share the segment)
    times, distances = p.stop_times_s, p.stop_distances_m
    return (times[i - 1] + (times[i] - times[i - 1]) * w, distances[i - 1] + (distances[i] - distances[i - 1]) * w)


def protective_distance(robot_speed: float, p: SafetyParams) -> float:
    """ISO/TS 15066 S_p = v_h (T_r + T_s) + v_r T_r + B + C + Z_d + Z_r, with T_s and B at ``robot_speed``.

    v_h follows ISO 13855: the close-approach speed (2.0 m/s) if that gives at most ``close_range_m``
    (0.5 m), otherwise the walking speed (1.6 m/s) with the result not below ``close_range_m``.
    """
    t_s, b = stopping(robot_speed, p)
    fixed = robot_speed * p.reaction_time_s + b + p.intrusion_m + p.human_uncertainty_m + p.robot_uncertainty_m
    t = p.reaction_time_s + t_s
    close = p.human_speed_close * t + fixed
    if close <= p.close_range_m:
        return close
    return max(p.human_speed * t + fixed, p.close_range_m)


def stop_distance(robot_speed: float, p: SafetyParams) -> float:
    """Separation below which the robot must be stopped: S_p or the study's fixed zone, whichever is larger."""
    return max(protective_distance(robot_speed, p), p.exclusion_zone_m)


def slowdown_distance(stop: float, semaphore: str, p: SafetyParams) -> float:
    """Where slowing starts; a tired human (orange, red semaphore) gets a wider band."""
    if semaphore == "green":
        widening = 0.0
    elif semaphore == "orange":
        widening = p.orange_widening_m
    elif semaphore == "red":
        widening = p.red_widening_m
    else:
        raise ValueError(f"semaphore must be one of {', '.join(SEMAPHORE)}, got {semaphore!r}")
    return stop + p.slowdown_band_m + widening


def ramp(distance: float, stop: float, slowdown: float) -> float:
    """1 beyond the slow-down distance, 0 at or inside the stop distance, linear in between."""
    if distance >= slowdown:
        return 1.0
    if distance <= stop:
        return 0.0
    return (distance - stop) / (slowdown - stop)


def speed_scale(distance: float, robot_speed: float, semaphore: str, p: SafetyParams) -> float:
    """The largest speed factor s in [0, 1] the separation allows, S_p taken at the slowed speed.

    A slower robot has a smaller S_p (v_r T_r, and shorter stops), so s solves s = ramp(d; stop(s v_r), slow(s v_r));
    the right-hand side falls as s grows, so the fixed point is unique.
    """

    def allowed(s: float) -> float:
        stop = stop_distance(s * robot_speed, p)
        return ramp(distance, stop, slowdown_distance(stop, semaphore, p))

    at_full = allowed(1.0)
    if at_full >= 1.0:
        return 1.0
    at_rest = allowed(0.0)
    if at_rest <= 0.0:
        return 0.0
    if robot_speed <= 0.0:
        return at_rest  # S_p does not depend on s
    # g(s) = allowed(s) - s falls from > 0 to < 0 and is piecewise linear. Bracket the root between the
    # kinks of the stop-data table, then regula falsi (Illinois) finds it exactly within a linear piece.
    lo, hi = 0.0, 1.0
    g_lo, g_hi = at_rest - lo, at_full - hi
    for u in p.stop_speeds[1:]:
        s = u / robot_speed
        if s >= 1.0:
            break
        g = allowed(s) - s
        if g > 0:
            lo, g_lo = s, g
        else:
            hi, g_hi = s, g
            break
    side = 0
    for _ in range(60):
        s = lo + (hi - lo) * g_lo / (g_lo - g_hi)
        g = allowed(s) - s
        if abs(g) <= 1e-12 or hi - lo <= 1e-12:
            return s
        if g > 0:
            lo, g_lo = s, g
            if side == 1:
                g_hi *= 0.5
            side = 1
        else:
            hi, g_hi = s, g
            if side == -1:
                g_lo *= 0.5
            side = -1
    return lo


def classify(contact: bool, min_distance: float, stop: float, robot_moved: bool, throttled: bool) -> CycleClass:
    """The verdict of one cycle, most severe first."""
    if contact:
        return "collision"
    if robot_moved and min_distance < stop:
        return "separation_violation"
    if throttled:
        return "throttled"
    return "safe"


@dataclass(frozen=True)
class Proximity:
    """The closest robot-human pair at one instant."""

    distance: float  # signed: <= 0 means contact
    robot_link: int
    human_link: int
    point_on_human: Vec3

    @property
    def contact(self) -> bool:
        return self.distance <= CONTACT_TOLERANCE_M


def _rotations(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of quaternions (n, 4) in x, y, z, w order."""
    out = np.empty((len(q), 3, 3))
    for i in range(len(q)):
        _quat_matrix(q[i], out[i])
    return out


@numba.njit(cache=True)
def _quat_matrix(q: np.ndarray, m: np.ndarray) -> None:
    x, y, z, w = q[0], q[1], q[2], q[3]
    m[0, 0], m[0, 1], m[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    m[1, 0], m[1, 1], m[1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    m[2, 0], m[2, 1], m[2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)


def bounding_capsule(
    kind: str, dims: Vec3, pos: Vec3, orn: tuple[float, float, float, float]
) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule (end points in the link frame, radius) containing the primitive; exact for spheres and
    capsules, enclosing for boxes (along the longest edge, radius the half-diagonal of the other two)."""
    if kind == "sphere":
        half, radius = np.zeros(3), dims[0]
    elif kind == "capsule":
        half, radius = np.array([0.0, 0.0, dims[0] / 2]), dims[1]
    elif kind == "box":
        axis = int(np.argmax(dims))
        others = [d for i, d in enumerate(dims) if i != axis]
        half = np.zeros(3)
        half[axis] = dims[axis] / 2
        radius = float(np.hypot(others[0], others[1])) / 2
    else:
        raise ValueError(f"unsupported shape '{kind}'")
    rot = _rotations(np.asarray([orn], dtype=float))[0]
    centre = np.asarray(pos, dtype=float)
    return centre - rot @ half, centre + rot @ half, float(radius)


@numba.njit(cache=True)
def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Distance between segments p0-p1 and q0-q1 (either may be a point): clamped closest parameters."""
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-20  # squared lengths below this are points
    if a <= eps and e <= eps:
        s, t = 0.0, 0.0
    elif a <= eps:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            if denom <= 1e-12 * a * e:
                # (Nearly) parallel: the closest pair is not unique and the general formula cannot pick it;
                # the minimum is at an end of one of the segments (for nearly parallel ones, to within the
                # rounding that made them look parallel): the smallest of the four ends' distances.
                best = np.inf
                for s, t in (
                    (0.0, min(max(f / e, 0.0), 1.0)),
                    (1.0, min(max((b + f) / e, 0.0), 1.0)),
                    (min(max(-c / a, 0.0), 1.0), 0.0),
                    (min(max((b - c) / a, 0.0), 1.0), 1.0),
                ):
                    gx = rx + d1x * s - d2x * t
                    gy = ry + d1y * s - d2y * t
                    gz = rz + d1z * s - d2z * t
                    best = min(best, gx * gx + gy * gy + gz * gz)
                return np.sqrt(best)
            s = min(max((b * f - c * e) / denom, 0.0), 1.0)
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    gx = rx + d1x * s - d2x * t
    gy = ry + d1y * s - d2y * t
    gz = rz + d1z * s - d2z * t
    return np.sqrt(gx * gx + gy * gy + gz * gz)


@numba.njit(cache=True)
def segment_box_distance(p0: np.ndarray, p1: np.ndarray, e: np.ndarray, ts: np.ndarray) -> float:
    """Distance from segment p0-p1 (either end may equal the other: a point) to the box |x_i| <= e_i, both
    in the box's frame; 0 if they meet. ``ts`` is scratch space for 8 floats. The squared distance is convex
    in the segment parameter and one quadratic between the instants the segment crosses a face plane: each
    piece's minimum is closed-form."""
    ts[0] = 0.0
    n = 1
    for i in range(3):
        d = p1[i] - p0[i]
        if d != 0.0:
            for c in (-e[i], e[i]):
                t = (c - p0[i]) / d
                if 0.0 < t < 1.0:  # insertion sort: at most six crossings
                    m = n
                    while ts[m - 1] > t:
                        ts[m] = ts[m - 1]
                        m -= 1
                    ts[m] = t
                    n += 1
    ts[n] = 1.0
    n += 1
    best = np.inf
    for k in range(n - 1):
        ta, tb = ts[k], ts[k + 1]
        tm = 0.5 * (ta + tb)
        a = 0.0
        b = 0.0
        for i in range(3):
            d = p1[i] - p0[i]
            x = p0[i] + tm * d
            if x > e[i]:
                c = e[i]
            elif x < -e[i]:
                c = -e[i]
            else:
                continue
            a += d * d
            b += d * (p0[i] - c)
        t = ta if a <= 0.0 else min(max(-b / a, ta), tb)
        s = 0.0
        for i in range(3):
            x = p0[i] + t * (p1[i] - p0[i])
            g = abs(x) - e[i]
            if g > 0.0:
                s += g * g
        if s < best:
            best = s
    return np.sqrt(best)


@numba.njit(cache=True)
def _apply_at(m, im, origin, io, v, iv, out, iout) -> None:  # pragma: no cover - jitted
    """``out[iout] = origin[io] + m[im] @ v[iv]`` element by element and by index (no array views in the
    loops)."""
    for r in range(3):
        out[iout, r] = origin[io, r] + m[im, r, 0] * v[iv, 0] + m[im, r, 1] * v[iv, 1] + m[im, r, 2] * v[iv, 2]


@numba.njit(cache=True)
def _mul_at(a, ia, b, ib, out, io) -> None:  # pragma: no cover - jitted
    """``out[io] = a[ia] @ b[ib]`` element by element and by index."""
    for r in range(3):
        for c in range(3):
            out[io, r, c] = a[ia, r, 0] * b[ib, 0, c] + a[ia, r, 1] * b[ib, 1, c] + a[ia, r, 2] * b[ib, 2, c]


@numba.njit(cache=True)
def forward_kinematics(
    base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot
):  # pragma: no cover - jitted
    """World inertial frames (positions (n, 3), rotations (n, 3, 3)) of every link; see KinematicTree."""
    n = len(parent)
    pos, rot, scratch = _fk_buffers(n)
    _fk_into(base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot, pos, rot, scratch)
    return pos[:n], rot[:n], rot[n]


@numba.njit(cache=True)
def _fk_buffers(n: int):  # pragma: no cover - jitted
    """Forward kinematics work space for a tree of ``n`` links: positions and rotations of the links and,
    last, the base (n + 1 each), and three 3x3 matrices plus a vector (see _fk_into)."""
    return np.empty((n + 1, 3)), np.empty((n + 1, 3, 3)), (np.empty((3, 3, 3)), np.empty((1, 3)))


@numba.njit(cache=True)
def _fk_into(
    base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot, pos, rot, scratch
):  # pragma: no cover - jitted
    """forward_kinematics into ``pos`` and ``rot`` (see _fk_buffers: entry n is the base's). The monitor poses
    every instant in the same buffers, by index: no allocation and no array view per link."""
    n = len(parent)
    for r in range(3):
        pos[n, r] = base_pos[r]
    _quat_matrix(base_orn, rot[n])
    m3, pj = scratch  # m3: the joint frame, the joint's rotation and the link frame (rj, rq, rl)
    for j in range(n):
        pi = n if parent[j] < 0 else parent[j]
        _apply_at(rot, pi, pos, pi, joint_pos, j, pj, 0)
        _mul_at(rot, pi, joint_rot, j, m3, 0)
        # Rodrigues: rotation by q about the unit axis (identity for fixed joints, whose axis is zero).
        x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
        c, s_ = np.cos(q[j]), np.sin(q[j])
        t = 1.0 - c
        m3[1, 0, 0], m3[1, 0, 1], m3[1, 0, 2] = c + x * x * t, x * y * t - z * s_, x * z * t + y * s_
        m3[1, 1, 0], m3[1, 1, 1], m3[1, 1, 2] = y * x * t + z * s_, c + y * y * t, y * z * t - x * s_
        m3[1, 2, 0], m3[1, 2, 1], m3[1, 2, 2] = z * x * t - y * s_, z * y * t + x * s_, c + z * z * t
        if x == 0.0 and y == 0.0 and z == 0.0:
            for r in range(3):
                for cc in range(3):
                    m3[1, r, cc] = 1.0 if r == cc else 0.0
        _mul_at(m3, 0, m3, 1, m3, 2)
        _apply_at(m3, 2, pj, 0, inertial_pos, j, pos, j)
        _mul_at(m3, 2, inertial_rot, j, rot, j)


@numba.njit(cache=True)
def _capsules(
    base_pos,
    base_orn,
    q,
    parent,
    joint_pos,
    joint_rot,
    axis,
    inertial_pos,
    inertial_rot,
    links,
    c0,
    c1,
    box_pos,
    box_rot,
    half,
    fk,
    w0,
    w1,
    bp,
    br,
):  # pragma: no cover - jitted
    """World end points of every link's capsule (into ``w0``, ``w1``) and world frames of the boxes (into
    ``bp``, ``br``; the other links' entries are left alone). ``fk``: forward kinematics buffers (see
    _fk_buffers)."""
    pos, rot, scratch = fk
    _fk_into(base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot, pos, rot, scratch)
    n = len(parent)
    for i in range(len(links)):
        li = n if links[i] < 0 else links[i]
        _apply_at(rot, li, pos, li, c0, i, w0, i)
        _apply_at(rot, li, pos, li, c1, i, w1, i)
        if half[i, 0] > 0.0:
            _apply_at(rot, li, pos, li, box_pos, i, bp, i)
            _mul_at(rot, li, box_rot, i, br, i)


@numba.njit(cache=True)
def _to_frame(origin: np.ndarray, rot: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``x`` in the frame (origin, rotation): rot^T (x - origin)."""
    for r in range(3):
        out[r] = rot[0, r] * (x[0] - origin[0]) + rot[1, r] * (x[1] - origin[1]) + rot[2, r] * (x[2] - origin[2])


@numba.njit(cache=True)
def _box_bound(origin, rot, half, p0, p1, radius, l0, l1, ts) -> float:  # pragma: no cover - jitted
    """Lower bound on the distance from a box (world frame, half extents) to anything inside the capsule
    p0-p1 of ``radius``: exact for that capsule when they are apart, -inf when they touch (no information:
    the penetration depth of a box is not the capsule formula)."""
    _to_frame(origin, rot, p0, l0)
    _to_frame(origin, rot, p1, l1)
    d = segment_box_distance(l0, l1, half, ts) - radius
    return d - BOX_SLACK_M if d > 0.0 else -np.inf


@numba.njit(cache=True)
def _box_refined(
    i, j, v, a0, a1, a_rad, abp, abr, a_half, b0, b1, b_rad, bbp, bbr, b_half, l0, l1, ts
) -> float:  # pragma: no cover - jitted
    """Pair (i, j)'s capsule distance ``v`` raised by the exact box-capsule distance where a box is apart."""
    if a_half[i, 0] > 0.0:
        v = max(v, _box_bound(abp[i], abr[i], a_half[i], b0[j], b1[j], b_rad[j], l0, l1, ts))
    if b_half[j, 0] > 0.0:
        v = max(v, _box_bound(bbp[j], bbr[j], b_half[j], a0[i], a1[i], a_rad[i], l0, l1, ts))
    return v


@numba.njit(cache=True)
def _spheres(w0: np.ndarray, w1: np.ndarray, rad: np.ndarray, c: np.ndarray, r: np.ndarray) -> None:
    """Centres (into ``c``) and radii (into ``r``) of spheres around capsules (end points w0, w1, radii rad)."""
    for i in range(len(rad)):
        for k in range(3):
            c[i, k] = 0.5 * (w0[i, k] + w1[i, k])
        d0, d1, d2 = w1[i, 0] - w0[i, 0], w1[i, 1] - w0[i, 1], w1[i, 2] - w0[i, 2]
        r[i] = 0.5 * np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + rad[i]


@numba.njit(cache=True)
def _displacement(w0, w1, e0, e1, out) -> None:  # pragma: no cover - jitted
    """Per capsule (into ``out``), the farther of its two end points' moves from (e0, e1) to (w0, w1): no
    point of the segment moved more, so a distance between segments changes by at most the two capsules' sum."""
    for i in range(len(w0)):
        d0, d1, d2 = w0[i, 0] - e0[i, 0], w0[i, 1] - e0[i, 1], w0[i, 2] - e0[i, 2]
        f0, f1, f2 = w1[i, 0] - e1[i, 0], w1[i, 1] - e1[i, 1], w1[i, 2] - e1[i, 2]
        out[i] = np.sqrt(max(d0 * d0 + d1 * d1 + d2 * d2, f0 * f0 + f1 * f1 + f2 * f2))


@numba.njit(cache=True)
def _row(
    a0, a1, a_rad, abp, abr, a_half, ac, ar, b0, b1, b_rad, bbp, bbr, b_half, bc, br, prior, out, loose, l0, l1, ts
) -> float:  # pragma: no cover - jitted
    """One instant's pair bounds into ``out`` (and the capsule or sphere distances before any box is
    refined into ``loose``); returns their minimum. ``prior`` holds lower bounds known beforehand (or -inf);
    ``ac``, ``ar`` and ``bc``, ``br`` the bounding spheres of a's and b's capsules (see _spheres).

    A pair whose known bound or bounding spheres are more than CULL_M beyond the smallest bound found keeps
    that cheaper bound; the others get their capsules' distance (exact for capsules and spheres, a lower
    bound for a box through its enclosing capsule), raised to the exact box-capsule distance for a box and
    a separate capsule or sphere (two boxes: each box against the other's capsule, the larger). The
    minimum is the same as with no pair culled."""
    na, nb = len(a0), len(b0)
    first = 0
    for i in range(na):
        for j in range(nb):
            d0, d1, d2 = ac[i, 0] - bc[j, 0], ac[i, 1] - bc[j, 1], ac[i, 2] - bc[j, 2]
            p = i * nb + j
            loose[p] = max(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - ar[i] - br[j], prior[p])
            if loose[p] < loose[first]:
                first = p
    # The pair of the smallest cheap bound sets a first minimum that prunes the rest.
    best = np.inf
    for n in range(na * nb + 1):
        p = first if n == 0 else n - 1
        if n > 0 and p == first:
            continue
        if n == 0 or loose[p] < best + CULL_M:
            i, j = p // nb, p % nb
            loose[p] = segment_distance(a0[i], a1[i], b0[j], b1[j]) - a_rad[i] - b_rad[j]
            out[p] = _box_refined(
                i, j, loose[p], a0, a1, a_rad, abp, abr, a_half, b0, b1, b_rad, bbp, bbr, b_half, l0, l1, ts
            )
            best = min(best, out[p])
        else:
            out[p] = loose[p]
    return best


@numba.njit(cache=True)
def _same_pose(pos: np.ndarray, orn: np.ndarray, q: np.ndarray, k: int, m: int) -> bool:
    """Whether poses ``k`` and ``m`` of a batch are the same."""
    for r in range(3):
        if pos[k, r] != pos[m, r]:
            return False
    for r in range(4):
        if orn[k, r] != orn[m, r]:
            return False
    for r in range(q.shape[1]):  # noqa: SIM110 - numba cannot compile all() over a generator
        if q[k, r] != q[m, r]:
            return False
    return True


@numba.njit(cache=True)
def _link_buffers(n: int):  # pragma: no cover - jitted
    """Per-link work space of one body in _pair_bounds: capsule end points (current and spare), box frames
    (zero for links without a box), bounding spheres (centres, radii) and displacements."""
    return (
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.zeros((n, 3)),
        np.zeros((n, 3, 3)),
        np.empty((n, 3)),
        np.empty(n),
        np.zeros(n),
    )


@numba.njit(cache=True)
def _pair_bounds(
    a_pos,
    a_orn,
    a_q,
    a_parent,
    a_jpos,
    a_jrot,
    a_axis,
    a_ipos,
    a_irot,
    a_links,
    a_c0,
    a_c1,
    a_rad,
    a_bpos,
    a_brot,
    a_half,
    b_pos,
    b_orn,
    b_q,
    b_parent,
    b_jpos,
    b_jrot,
    b_axis,
    b_ipos,
    b_irot,
    b_links,
    b_c0,
    b_c1,
    b_rad,
    b_bpos,
    b_brot,
    b_half,
):  # pragma: no cover - jitted
    """Pair bounds (m, na * nb) and each row's smallest for m pose pairs (row k: a's and b's k-th pose).

    The last instant first, then backwards, each instant with the next one's capsule (or sphere) distances,
    lowered by how far the capsules moved in between, as known bounds (see _row): pairs far from the closest
    one cost little. A body in the same pose as at the next instant keeps its capsules; both: the same row."""
    m = len(a_q)
    na, nb = len(a_links), len(b_links)
    out = np.empty((m, na * nb))
    lowest = np.empty(m)
    loose = np.empty(na * nb)
    loose_next = np.empty(na * nb)
    prior = np.full(na * nb, -np.inf)
    l0 = np.empty(3)
    l1 = np.empty(3)
    ts = np.empty(8)
    fa, fb = _fk_buffers(len(a_parent)), _fk_buffers(len(b_parent))
    a0, a1, an0, an1, abp, abr, ac, ar, da = _link_buffers(na)
    b0, b1, bn0, bn1, bbp, bbr, bc, br, db = _link_buffers(nb)
    _capsules(
        a_pos[m - 1],
        a_orn[m - 1],
        a_q[m - 1],
        a_parent,
        a_jpos,
        a_jrot,
        a_axis,
        a_ipos,
        a_irot,
        a_links,
        a_c0,
        a_c1,
        a_bpos,
        a_brot,
        a_half,
        fa,
        a0,
        a1,
        abp,
        abr,
    )
    _capsules(
        b_pos[m - 1],
        b_orn[m - 1],
        b_q[m - 1],
        b_parent,
        b_jpos,
        b_jrot,
        b_axis,
        b_ipos,
        b_irot,
        b_links,
        b_c0,
        b_c1,
        b_bpos,
        b_brot,
        b_half,
        fb,
        b0,
        b1,
        bbp,
        bbr,
    )
    _spheres(a0, a1, a_rad, ac, ar)
    _spheres(b0, b1, b_rad, bc, br)
    lowest[m - 1] = _row(
        a0,
        a1,
        a_rad,
        abp,
        abr,
        a_half,
        ac,
        ar,
        b0,
        b1,
        b_rad,
        bbp,
        bbr,
        b_half,
        bc,
        br,
        prior,
        out[m - 1],
        loose,
        l0,
        l1,
        ts,
    )
    for k in range(m - 2, -1, -1):
        a_same = _same_pose(a_pos, a_orn, a_q, k, k + 1)
        b_same = _same_pose(b_pos, b_orn, b_q, k, k + 1)
        if a_same and b_same:
            out[k] = out[k + 1]
            lowest[k] = lowest[k + 1]
            continue  # ``loose`` still holds this pose pair's
        loose_next[:] = loose
        if a_same:
            da[:] = 0.0
        else:  # this instant's capsules into the spare buffers, then those are the current ones
            _capsules(
                a_pos[k],
                a_orn[k],
                a_q[k],
                a_parent,
                a_jpos,
                a_jrot,
                a_axis,
                a_ipos,
                a_irot,
                a_links,
                a_c0,
                a_c1,
                a_bpos,
                a_brot,
                a_half,
                fa,
                an0,
                an1,
                abp,
                abr,
            )
            _displacement(an0, an1, a0, a1, da)
            a0, a1, an0, an1 = an0, an1, a0, a1
            _spheres(a0, a1, a_rad, ac, ar)
        if b_same:
            db[:] = 0.0
        else:
            _capsules(
                b_pos[k],
                b_orn[k],
                b_q[k],
                b_parent,
                b_jpos,
                b_jrot,
                b_axis,
                b_ipos,
                b_irot,
                b_links,
                b_c0,
                b_c1,
                b_bpos,
                b_brot,
                b_half,
                fb,
                bn0,
                bn1,
                bbp,
                bbr,
            )
            _displacement(bn0, bn1, b0, b1, db)
            b0, b1, bn0, bn1 = bn0, bn1, b0, b1
            _spheres(b0, b1, b_rad, bc, br)
        for i in range(na):
            for j in range(nb):
                prior[i * nb + j] = loose_next[i * nb + j] - da[i] - db[j]
        lowest[k] = _row(
            a0,
            a1,
            a_rad,
            abp,
            abr,
            a_half,
            ac,
            ar,
            b0,
            b1,
            b_rad,
            bbp,
            bbr,
            b_half,
            bc,
            br,
            prior,
            out[k],
            loose,
            l0,
            l1,
            ts,
        )
    return out, lowest


@numba.njit(cache=True)
def _below(bound: np.ndarray, limit: float, skip: int) -> np.ndarray:
    """Indices of the entries of ``bound`` below ``limit`` but ``skip``, by value (ties: by index)."""
    out = np.empty(len(bound), dtype=np.int64)
    n = 0
    for p in range(len(bound)):
        if p != skip and bound[p] < limit:
            m = n  # insertion sort: a handful of candidates at most
            while m > 0 and bound[out[m - 1]] > bound[p]:
                out[m] = out[m - 1]
                m -= 1
            out[m] = p
            n += 1
    return out[:n]


# (base positions (m, 3), base quaternions xyzw (m, 4), joint values by joint index (m, n))
Poses = tuple[np.ndarray, np.ndarray, np.ndarray]


class _Body:
    """One body's kinematic tree and the bounding capsules of its collision links."""

    def __init__(self, sim: Simulator, body: str, links: list[int]) -> None:
        self.body, self.links = body, list(links)
        tree = sim.kinematic_tree(body)
        caps = []
        n = len(self.links)
        box_pos, box_rot, half = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3))  # zero: not a box
        for i, link in enumerate(self.links):
            shapes = sim.collision_primitives(body, link)
            if len(shapes) != 1:
                raise ValueError(f"body '{body}' link {link}: expected one collision primitive, got {len(shapes)}")
            caps.append(bounding_capsule(*shapes[0]))
            kind, dims, pos, orn = shapes[0]
            if kind == "box":
                box_pos[i], box_rot[i], half[i] = pos, _rotations(np.asarray([orn], dtype=float))[0], dims
                half[i] /= 2
        self.n_joints = len(tree.parent)
        self.data = (
            tree.parent,
            tree.joint_pos,
            tree.joint_rot,
            tree.axis,
            tree.inertial_pos,
            tree.inertial_rot,
            np.array(self.links, dtype=np.int64),
            np.array([c[0] for c in caps]),
            np.array([c[1] for c in caps]),
            np.array([c[2] for c in caps]),
            box_pos,
            box_rot,
            half,
        )


def make_poses(position, orientation, joints) -> Poses:
    """One pose as a batch of one."""
    return (
        np.asarray([position], dtype=float),
        np.asarray([orientation], dtype=float),
        np.asarray([joints], dtype=float),
    )


class DistanceMonitor:
    """Exact minimum distance between two bodies' collision links, cheap when most pairs are far apart.

    Every link is enclosed in a capsule. :meth:`bounds` poses the capsules by its own forward kinematics
    (no PyBullet call) and returns a lower bound on every pair's distance: for the pairs near the closest
    one the capsule-capsule distance (exact for spheres and capsules) or the exact box-capsule distance
    (PyBullet rounds the box edges by under a millimetre), for the others something cheaper. :meth:`exact`
    then makes PyBullet's closest-point query pair by pair, in order of bound, until no remaining bound can
    beat the best exact distance (branch and bound): one query in the usual case, and always the exact
    minimum.
    """

    def __init__(self, sim: Simulator, robot: str, robot_links: list[int], human: str, human_links: list[int]) -> None:
        self.sim, self.robot, self.human = sim, robot, human
        self._r = _Body(sim, robot, robot_links)
        self._h = _Body(sim, human, human_links)
        self.queries = 0  # exact closest-point queries made, for the benchmark

    def bounds(self, robot: Poses, human: Poses) -> tuple[np.ndarray, np.ndarray]:
        """For m pose pairs: lower bounds on every link pair's distance (m, n_robot * n_human, robot-major) and
        each row's smallest. Pure computation: the simulator's bodies are not touched."""
        return _pair_bounds(*robot, *self._r.data, *human, *self._h.data)

    def exact(self, bound: np.ndarray) -> Proximity:
        """The closest pair, exactly, in the simulator's current poses (which ``bound`` must describe)."""
        first = int(bound.argmin())
        best = self._query(first, _FAR)
        if best is None:
            raise RuntimeError("no robot-human pair within 100 m: bodies missing from the scene")
        # Then, in order of bound, every other pair whose bound could beat the best exact distance found.
        for k in _below(bound, best.distance + 1e-9, first).tolist():
            if bound[k] >= best.distance + 1e-9:
                break  # no remaining pair can be closer
            hit = self._query(k, max(best.distance, 0.0) + 1e-6)
            if hit is not None and hit.distance < best.distance:
                best = hit
        return best

    def _query(self, pair: int, limit: float) -> Proximity | None:
        """PyBullet's exact distance of link pair ``pair`` (robot-major), None beyond ``limit``."""
        i, j = divmod(pair, len(self._h.links))
        robot_link, human_link = self._r.links[i], self._h.links[j]
        hit = self.sim.closest(self.robot, robot_link, self.human, human_link, limit)
        self.queries += 1
        return None if hit is None else Proximity(hit[0], robot_link, human_link, hit[2])

    def current_pose(self, body: str) -> Poses:
        position, orientation = self.sim.base_pose(body)
        return make_poses(position, orientation, self.sim.joint_values(body))

    def measure(self) -> Proximity:
        """The closest pair in the simulator's current poses (reads them back: for tests and tools)."""
        bound = self.bounds(self.current_pose(self.robot), self.current_pose(self.human))[0]
        return self.exact(bound[0])
