"""The distance monitor: the exact minimum distance between a robot's and a human's collision links.

:class:`DistanceMonitor` encloses every link in a capsule, poses the capsules with its own forward kinematics
(:mod:`.geometry`; no PyBullet call), bounds every link pair from below (capsule distance, exact box-capsule
distance for the boxes; bounding spheres or the next instant's distance less the motion for pairs that cannot
be closest), and queries PyBullet's exact distance, in order of bound, only until no remaining pair can beat
the best one (branch and bound): far-apart links cost nothing and the answer is still the exact minimum over
all pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from fatigue_auction.twin.cycle_class import CONTACT_TOLERANCE_M
from fatigue_auction.twin.geometry import (
    bounding_capsule,
    bounding_spheres,
    fk_buffers,
    max_displacement,
    pose_capsules,
    rotations,
    segment_box_distance,
    segment_distance,
    to_frame,
)
from fatigue_auction.twin.sim import Simulator, Vec3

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
class Proximity:
    """The closest robot-human pair at one instant."""

    distance: float  # signed: <= 0 means contact
    robot_link: int
    human_link: int
    point_on_human: Vec3

    @property
    def contact(self) -> bool:
        return self.distance <= CONTACT_TOLERANCE_M


@numba.njit(cache=True)
def _box_bound(origin, rot, half, p0, p1, radius, l0, l1, ts) -> float:  # pragma: no cover - jitted
    """Lower bound on the distance from a box (world frame, half extents) to anything inside the capsule
    p0-p1 of ``radius``: exact for that capsule when they are apart, -inf when they touch (no information:
    the penetration depth of a box is not the capsule formula)."""
    to_frame(origin, rot, p0, l0)
    to_frame(origin, rot, p1, l1)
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
def _row(
    a0, a1, a_rad, abp, abr, a_half, ac, ar, b0, b1, b_rad, bbp, bbr, b_half, bc, br, prior, out, loose, l0, l1, ts
) -> float:  # pragma: no cover - jitted
    """One instant's pair bounds into ``out`` (and the capsule or sphere distances before any box is
    refined into ``loose``); returns their minimum. ``prior`` holds lower bounds known beforehand (or -inf);
    ``ac``, ``ar`` and ``bc``, ``br`` the bounding spheres of a's and b's capsules (see bounding_spheres).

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
    fa, fb = fk_buffers(len(a_parent)), fk_buffers(len(b_parent))
    a0, a1, an0, an1, abp, abr, ac, ar, da = _link_buffers(na)
    b0, b1, bn0, bn1, bbp, bbr, bc, br, db = _link_buffers(nb)
    pose_capsules(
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
    pose_capsules(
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
    bounding_spheres(a0, a1, a_rad, ac, ar)
    bounding_spheres(b0, b1, b_rad, bc, br)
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
            pose_capsules(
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
            max_displacement(an0, an1, a0, a1, da)
            a0, a1, an0, an1 = an0, an1, a0, a1
            bounding_spheres(a0, a1, a_rad, ac, ar)
        if b_same:
            db[:] = 0.0
        else:
            pose_capsules(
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
            max_displacement(bn0, bn1, b0, b1, db)
            b0, b1, bn0, bn1 = bn0, bn1, b0, b1
            bounding_spheres(b0, b1, b_rad, bc, br)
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
                box_pos[i], box_rot[i], half[i] = pos, rotations(np.asarray([orn], dtype=float))[0], dims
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
