"""The distance monitor's geometry, compiled (numba): capsules around collision primitives, exact
segment-segment and segment-box distances, and forward kinematics of a body's kinematic tree.

The monitor (:mod:`.distance`) poses every link's bounding capsule with :func:`pose_capsules` (its own
forward kinematics, no PyBullet call) and bounds the link pairs' distances with the segment distances; the tests
check the kinematics against PyBullet's to 1e-9 m. The kernels work by index into preallocated buffers: no
array view and no allocation per link.
"""

from __future__ import annotations

import numba
import numpy as np

from fatigue_auction.twin.sim import Vec3


def rotations(q: np.ndarray) -> np.ndarray:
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
    rot = rotations(np.asarray([orn], dtype=float))[0]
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
    pos, rot, scratch = fk_buffers(n)
    _fk_into(base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot, pos, rot, scratch)
    return pos[:n], rot[:n], rot[n]


@numba.njit(cache=True)
def fk_buffers(n: int):  # pragma: no cover - jitted
    """Forward kinematics work space for a tree of ``n`` links: positions and rotations of the links and,
    last, the base (n + 1 each), and three 3x3 matrices plus a vector (see _fk_into)."""
    return np.empty((n + 1, 3)), np.empty((n + 1, 3, 3)), (np.empty((3, 3, 3)), np.empty((1, 3)))


@numba.njit(cache=True)
def _fk_into(
    base_pos, base_orn, q, parent, joint_pos, joint_rot, axis, inertial_pos, inertial_rot, pos, rot, scratch
):  # pragma: no cover - jitted
    """forward_kinematics into ``pos`` and ``rot`` (see fk_buffers: entry n is the base's). The monitor poses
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
def pose_capsules(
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
    fk_buffers)."""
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
def to_frame(origin: np.ndarray, rot: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``x`` in the frame (origin, rotation): rot^T (x - origin)."""
    for r in range(3):
        out[r] = rot[0, r] * (x[0] - origin[0]) + rot[1, r] * (x[1] - origin[1]) + rot[2, r] * (x[2] - origin[2])


@numba.njit(cache=True)
def bounding_spheres(w0: np.ndarray, w1: np.ndarray, rad: np.ndarray, c: np.ndarray, r: np.ndarray) -> None:
    """Centres (into ``c``) and radii (into ``r``) of spheres around capsules (end points w0, w1, radii rad)."""
    for i in range(len(rad)):
        for k in range(3):
            c[i, k] = 0.5 * (w0[i, k] + w1[i, k])
        d0, d1, d2 = w1[i, 0] - w0[i, 0], w1[i, 1] - w0[i, 1], w1[i, 2] - w0[i, 2]
        r[i] = 0.5 * np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + rad[i]


@numba.njit(cache=True)
def max_displacement(w0, w1, e0, e1, out) -> None:  # pragma: no cover - jitted
    """Per capsule (into ``out``), the farther of its two end points' moves from (e0, e1) to (w0, w1): no
    point of the segment moved more, so a distance between segments changes by at most the two capsules' sum."""
    for i in range(len(w0)):
        d0, d1, d2 = w0[i, 0] - e0[i, 0], w0[i, 1] - e0[i, 1], w0[i, 2] - e0[i, 2]
        f0, f1, f2 = w1[i, 0] - e1[i, 0], w1[i, 1] - e1[i, 1], w1[i, 2] - e1[i, 2]
        out[i] = np.sqrt(max(d0 * d0 + d1 * d1 + d2 * d2, f0 * f0 + f1 * f1 + f2 * f2))
