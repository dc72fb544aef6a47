"""Separation monitoring of a cell step: every robot-human pair at every sub-step instant, exactly.

The sweeps move each agent through the step's instants (its own timers) and give the poses the monitors check.
Every one of the ``substeps`` instants is checked for every robot-human pair: the monitor's own forward
kinematics poses bounding capsules of all links (exact for the capsules and spheres) without touching
PyBullet; the end of the step (every pair), and any instant and human whose bound could undercut a
robot's smallest exact distance found, are then measured with PyBullet's closest-point query. A robot's
minimum distance is the exact minimum over the instants and humans, so contacts and separation
violations between samples are not missed, and a cycle usually costs one query per pair.

One shortcut (``still_pairs`` of :class:`~fatigue_auction.twin.cell.FastPaths`): a robot and a human that
both held, at every instant, the pose they ended the last step in are exactly as far apart as measured then,
so their pair costs no bound and no query.
"""

from __future__ import annotations

import math

import numpy as np

from fatigue_auction.twin import human_body
from fatigue_auction.twin.cell.scene import Scene
from fatigue_auction.twin.distance import DistanceMonitor, Proximity
from fatigue_auction.twin.human_body import HumanAvatar, HumanState, Posture, posture
from fatigue_auction.twin.layout import HumanStation
from fatigue_auction.twin.robot import RobotState
from fatigue_auction.twin.sim import Simulator, Vec3


def sweep_robot(r: RobotState, n: int, dt: float, scale: float) -> tuple[list[np.ndarray], bool, bool]:
    """A robot through a step's ``n`` instants at speed factor ``scale``: its joint vectors, whether it moved
    and whether its command finished."""
    if not r.busy:  # idle: where it is at every instant
        return [r.q] * n, False, False
    qs, moved, done = [], False, False
    for _ in range(n):
        m, fin = r.step(dt, scale)
        moved |= m
        done |= fin
        qs.append(r.q)
    return qs, moved, done


def sweep_human(
    hu: HumanState, o: HumanAvatar, n: int, dt: float, stations: dict[str, HumanStation], speed: float, blend_s: float
) -> tuple[list[Posture], bool]:
    """A human through a step's ``n`` instants: its postures and whether its command finished."""
    if not hu.busy:  # idle: standing where it is at every instant
        return [posture(o, hu, stations, blend_s)] * n, False
    postures, done = [], False
    held = None  # not walking: the posture depends only on whether it reaches and how far into the blend
    walking = o.walking
    for _ in range(n):
        done |= hu.step(dt, speed, stations)
        if hu.walking:  # (what posture gives)
            postures.append(walking(hu.xy, hu.yaw, hu.odometer))
            continue
        # (mypy keeps hu.busy narrowed to True from the test above, across hu.step, which changes it)
        reaching = hu.busy and hu.reach  # type: ignore[redundant-expr]
        key = (reaching, hu.station, min(hu.worked / blend_s, 1.0) if reaching else 0.0)
        if held is None or held[0] != key:
            held = (key, posture(o, hu, stations, blend_s))
        postures.append(held[1])
    return postures, done


class Separation:
    """The distance monitors of every robot-human pair and what the end of the last step left."""

    def __init__(self, sim: Simulator, scene: Scene, forearm: float, still_pairs: bool = True) -> None:
        self.sim, self.scene, self._forearm = sim, scene, forearm
        self.still_pairs = still_pairs
        robots, avatars = scene.robots, scene.avatars
        self._monitors = [
            [DistanceMonitor(sim, r.name, r.collision_links, o.name, o.collision_links) for o in avatars]
            for r in robots
        ]
        for o in avatars:
            if sorted(o.joint_links) != list(range(len(sim.joints(o.name)))):
                raise ValueError(f"human '{o.name}': expected one revolute joint per link")
        # The avatar's joints are its links' (one revolute joint each): JOINTS order -> joint index order.
        self._joint_order = [np.argsort(o.joint_links) for o in avatars]
        self._bases = [tuple(np.asarray(a, dtype=float) for a in sim.base_pose(r.name)) for r in robots]  # fixed
        self._n_joints = [len(sim.joints(r.name)) for r in robots]
        self._base_batches: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._batches: dict[tuple[str, int], tuple[list, tuple]] = {}  # agent -> its last poses, pose batch
        self.nr, self.nh = len(robots), len(avatars)

    def monitor(self, robot: int, human: int) -> DistanceMonitor:
        """The distance monitor of robot ``robot`` and human ``human``."""
        return self._monitors[robot][human]

    def reset(self, qs: list[np.ndarray], postures: list[Posture]) -> list[list[Proximity]]:
        """Every pair's exact closest pair in the scene's poses (``qs``, ``postures``, shown), as the end of
        a last step."""
        rows = [[m.measure() for m in monitors] for monitors in self._monitors]
        self._region_memo: tuple[Proximity, Posture, str] | None = None  # the last closest pair's region
        self._elbows: dict[tuple[int, int], tuple[Posture, Vec3]] = {}  # (human, forearm) -> posture, elbow
        self.end_step(rows, [[q] for q in qs], [[pz] for pz in postures])
        return rows

    def end_step(self, ends: list[list[Proximity]], qs: list[list[np.ndarray]], postures: list[list[Posture]]) -> None:
        """Remember the end of a step: every pair's exact closest pair, and every agent's last pose."""
        self.last = [[e.distance for e in row] for row in ends]  # what the next step's speed scales use
        self.end_prox = ends
        self.end_q = [q[-1] for q in qs]
        self.end_posture = [pz[-1] for pz in postures]

    def moving_pairs(
        self, qs: list[list[np.ndarray]], moved: list[bool], postures: list[list[Posture]]
    ) -> tuple[list[list[int]], list[bool]]:
        """Per robot, the humans whose pair with it moved during the step, and which robots held still.

        A robot or human that held the pose it ended the last step in at every instant of this one is
        still: a pair of still agents is exactly as far apart at every instant as measured then. (A robot
        that advanced on its trajectory counts as moving even if the advance was too small to show.)"""
        nr, nh = self.nr, self.nh
        if not self.still_pairs:
            return [list(range(nh)) for _ in range(nr)], [False] * nr
        end_q, end_posture = self.end_q, self.end_posture
        robot_still = [
            not moved[i] and (all(q is end_q[i] for q in qs[i]) or all(np.array_equal(q, end_q[i]) for q in qs[i]))
            for i in range(nr)
        ]
        human_still = [all(pz is end_posture[j] or pz == end_posture[j] for pz in postures[j]) for j in range(nh)]
        return [[j for j in range(nh) if not (robot_still[i] and human_still[j])] for i in range(nr)], robot_still

    def measure_ends(
        self, moving: list[list[int]], qs: list[list[np.ndarray]], postures: list[list[Posture]]
    ) -> tuple[list[dict], list[list[Proximity]]]:
        """For every robot-human pair that moved (``moving[i]``: robot i's humans), the monitor's
        bounds of the step's instants and the exact closest pair at its end; still pairs keep the last step's
        exact distance. The scene ends in the step's last poses."""
        nr, nh = self.nr, self.nh
        robot_batch = {i: self.robot_batch(i, qs[i]) for i in range(nr) if moving[i]}
        human_batch = {j: self.human_batch(j, postures[j]) for j in sorted({j for row in moving for j in row})}
        bounds = [
            {j: self._monitors[i][j].bounds(robot_batch[i], human_batch[j]) for j in moving[i]} for i in range(nr)
        ]
        for i in range(nr):
            if moving[i]:
                self.scene.show_robot(i, qs[i][-1])
        for j in human_batch:
            self.scene.show_human(j, postures[j][-1])
        ends = [
            [
                self.end_prox[i][j] if j not in bounds[i] else self._monitors[i][j].exact(bounds[i][j][0][-1])
                for j in range(nh)
            ]
            for i in range(nr)
        ]
        return bounds, ends

    def closest(
        self,
        i: int,
        moving: list[int],
        bounds: dict,
        ends: list[Proximity],
        qs: list[np.ndarray],
        postures: list[list[Posture]],
        among: list[int] | None = None,
    ) -> tuple[Proximity, int, int, int]:
        """Robot ``i``'s exact closest pair over the step's instants and all humans (or the humans ``among``):
        (closest pair, its human, its instant, exact measurements made before the end). ``moving``,
        ``bounds`` and ``ends`` are robot ``i``'s from :meth:`measure_ends`."""
        n = len(qs)
        nh = self.nh
        if among is not None:
            moving = [j for j in moving if j in among]
            j_best = min(among, key=lambda j: ends[j].distance)
        else:
            j_best = 0 if nh == 1 else min(range(nh), key=lambda j: ends[j].distance)
        best, k_best, measured = ends[j_best], n - 1, 0
        if n == 1 or not moving:
            return best, j_best, k_best, measured
        # The earlier instants' smallest bounds, human-major: entry c is the c // (n - 1)-th human that
        # moved relative to this robot.
        parts = [bounds[j][1][:-1] for j in moving]
        lowest = parts[0] if len(parts) == 1 else np.concatenate(parts)
        lows = lowest.tolist()
        # (Usually no earlier instant can undercut the end: then there is nothing to sort.)
        for c in np.argsort(lowest).tolist() if min(lows) < best.distance else ():
            if lows[c] >= best.distance:
                break
            m, k = divmod(c, n - 1)
            j = moving[m]
            self.scene.show_robot(i, qs[k])
            self.scene.show_human(j, postures[j][k])
            prox = self._monitors[i][j].exact(bounds[j][0][k])
            measured += 1
            if prox.distance < best.distance:
                best, j_best, k_best = prox, j, k
        return best, j_best, k_best, measured

    def robot_batch(self, i: int, qs: list[np.ndarray]) -> tuple:
        """Robot ``i``'s pose batch for the monitor at the instants of ``qs`` (the last one again if the
        joint vectors are the same objects)."""
        last = self._batches.get(("robot", i))
        if last is not None and len(last[0]) == len(qs) and all(a is b for a, b in zip(last[0], qs, strict=True)):
            return last[1]
        n = len(qs)
        if (i, n) not in self._base_batches:  # the fixed base pose repeated for n instants
            pos, orn = self._bases[i]
            self._base_batches[i, n] = (np.repeat(pos[None], n, 0), np.repeat(orn[None], n, 0))
        rq = np.zeros((n, self._n_joints[i]))
        rq[:, : len(qs[0])] = qs
        batch = (*self._base_batches[i, n], rq)
        self._batches[("robot", i)] = (qs, batch)
        return batch

    def human_batch(self, j: int, postures: list[Posture]) -> tuple:
        """Human ``j``'s pose batch for the monitor at the instants of ``postures`` (the last one again if
        the postures are the same objects)."""
        last = self._batches.get(("human", j))
        if (
            last is not None
            and len(last[0]) == len(postures)
            and all(a is b for a, b in zip(last[0], postures, strict=True))
        ):
            return last[1]
        batch = (
            np.array([pz.pelvis for pz in postures], dtype=float),
            np.array([(0.0, 0.0, math.sin(pz.yaw / 2), math.cos(pz.yaw / 2)) for pz in postures]),
            np.array([pz.joints for pz in postures], dtype=float).take(self._joint_order[j], axis=1),
        )
        self._batches[("human", j)] = (postures, batch)
        return batch

    def region(self, prox: Proximity, j: int, posture: Posture) -> str:
        """The body region of ``prox``'s human point, human ``j`` in ``posture`` (shown in the scene)."""
        o = self.scene.avatars[j]
        memo = self._region_memo
        if memo is not None and memo[0] is prox and memo[1] is posture:
            return memo[2]  # a still cell: the same closest pair and posture as last step
        region = human_body.REGION[o.segments[prox.human_link]]
        if prox.human_link in o.forearm_links:
            key = (j, prox.human_link)
            if self._elbows.get(key, (None,))[0] is not posture:  # (a human at work holds its arm still)
                self._elbows[key] = (posture, self.sim.link_pose(o.name, prox.human_link)[0])
            if math.dist(self._elbows[key][1], prox.point_on_human) > self._forearm:
                region = "hand"
        self._region_memo = (prox, posture, region)
        return region
