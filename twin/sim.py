"""The one place that talks to PyBullet: a client and a registry of bodies by name.

Every other module of the cell names bodies ("robot", "human", "conveyor") and links by index; only this
wrapper knows PyBullet's body ids and call conventions. The cell is a kinematic twin: poses are set, never
integrated, so nothing here calls ``stepSimulation``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np


def _import_pybullet() -> ModuleType:
    """PyBullet writes its build time to stderr (from C) when imported, once per campaign worker: muted, so
    that a command's error output holds only what concerns the user."""
    sys.stderr.flush()
    try:
        saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    except OSError:  # no stderr to mute
        import pybullet

        return pybullet
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _import_pybullet()

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """A primitive: ``kind`` is "sphere", "capsule" (along local z), "box" (``size`` = full extents)."""

    kind: str
    radius: float = 0.0
    length: float = 0.0
    size: Vec3 = (0.0, 0.0, 0.0)
    offset: Vec3 = (0.0, 0.0, 0.0)
    orientation: Quat = IDENTITY


@dataclass(frozen=True)
class LinkSpec:
    """One link of a multibody made in code: a revolute joint at ``origin`` in the parent's frame."""

    name: str
    parent: int  # index of the parent link, -1 for the base
    origin: Vec3
    axis: Vec3
    shape: Shape | None  # None: a frame-only link between the revolute axes of a compound joint
    mass: float


@dataclass(frozen=True)
class JointInfo:
    index: int
    name: str
    revolute: bool
    lower: float
    upper: float
    max_velocity: float
    max_effort: float
    link_name: str


@dataclass(frozen=True)
class KinematicTree:
    """A body's joint chain as arrays, for forward kinematics outside PyBullet (see ``twin.safety``).

    Link ``j``'s inertial frame = parent's inertial frame (the base's for parent -1) x joint frame
    (``joint_pos``, ``joint_rot``) x rotation about ``axis`` by q_j (revolute joints only) x the link's
    inertial offset (``inertial_pos``, ``inertial_rot``): PyBullet's own convention.
    """

    parent: np.ndarray  # (n,) int64
    joint_pos: np.ndarray  # (n, 3)
    joint_rot: np.ndarray  # (n, 3, 3)
    axis: np.ndarray  # (n, 3), zero for fixed joints
    inertial_pos: np.ndarray  # (n, 3)
    inertial_rot: np.ndarray  # (n, 3, 3)


def _matrix(q: Sequence[float]) -> np.ndarray:
    return np.asarray(pb.getMatrixFromQuaternion(q)).reshape(3, 3)


class Simulator:
    """A PyBullet client (DIRECT unless ``gui``) with its bodies registered by name."""

    def __init__(self, gui: bool = False) -> None:
        self._cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.gui = gui
        self._ids: dict[str, int] = {}
        pb.setGravity(0, 0, -9.81, physicsClientId=self._cid)  # inverse dynamics includes gravity load
        if gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=self._cid)
            pb.resetDebugVisualizerCamera(3.2, 200, -30, (0.2, 0.8, 0.8), physicsClientId=self._cid)

    # -- building -------------------------------------------------------------------------------------
    def _register(self, name: str, body: int) -> None:
        if name in self._ids:
            raise ValueError(f"body '{name}' already exists")
        self._ids[name] = body

    def load_urdf(self, name: str, path: Path | str, position: Vec3, orientation: Quat = IDENTITY) -> None:
        """A fixed-base URDF body with the inertias written in the file."""
        body = pb.loadURDF(
            str(path),
            position,
            orientation,
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self._cid,
        )
        self._register(name, body)

    def _shape(self, shape: Shape | None, rgba: Sequence[float]) -> tuple[int, int]:
        if shape is None:
            return -1, -1
        kw: dict = {"physicsClientId": self._cid}
        args: dict[str, float | list[float]]
        if shape.kind == "sphere":
            geom, args = pb.GEOM_SPHERE, {"radius": shape.radius}
        elif shape.kind == "capsule":
            geom, args = pb.GEOM_CAPSULE, {"radius": shape.radius, "height": shape.length}
        elif shape.kind == "box":
            geom, args = pb.GEOM_BOX, {"halfExtents": [s / 2 for s in shape.size]}
        else:
            raise ValueError(f"unknown shape kind '{shape.kind}'")
        col = pb.createCollisionShape(
            geom, collisionFramePosition=shape.offset, collisionFrameOrientation=shape.orientation, **args, **kw
        )
        args = {"length": shape.length, **args} if geom == pb.GEOM_CAPSULE else args
        args.pop("height", None)
        vis = pb.createVisualShape(
            geom,
            rgbaColor=rgba,
            visualFramePosition=shape.offset,
            visualFrameOrientation=shape.orientation,
            **args,
            **kw,
        )
        return col, vis

    def add_box(self, name: str, center: Vec3, size: Vec3, rgba: Sequence[float] = (0.6, 0.6, 0.6, 1)) -> None:
        """A static box obstacle."""
        col, vis = self._shape(Shape("box", size=size), rgba)
        self._register(name, pb.createMultiBody(0, col, vis, center, physicsClientId=self._cid))

    def add_marker(self, name: str, position: Vec3, radius: float, rgba: Sequence[float]) -> None:
        """A visual-only sphere (no collision shape: distance queries never see it)."""
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=radius, rgbaColor=rgba, physicsClientId=self._cid)
        self._register(name, pb.createMultiBody(0, -1, vis, position, physicsClientId=self._cid))

    def add_multibody(
        self, name: str, base: Shape, base_mass: float, links: Sequence[LinkSpec], rgba: Sequence[float]
    ) -> None:
        """A multibody of revolute joints built from primitives (the human avatar)."""
        base_col, base_vis = self._shape(base, rgba)
        shapes = [self._shape(link.shape, rgba) for link in links]
        body = pb.createMultiBody(
            baseMass=base_mass,
            baseCollisionShapeIndex=base_col,
            baseVisualShapeIndex=base_vis,
            basePosition=(0, 0, 1),
            baseOrientation=IDENTITY,
            linkMasses=[link.mass for link in links],
            linkCollisionShapeIndices=[c for c, _ in shapes],
            linkVisualShapeIndices=[v for _, v in shapes],
            linkPositions=[link.origin for link in links],
            linkOrientations=[IDENTITY] * len(links),
            linkInertialFramePositions=[(0, 0, 0)] * len(links),
            linkInertialFrameOrientations=[IDENTITY] * len(links),
            linkParentIndices=[link.parent + 1 for link in links],  # PyBullet counts the base as 0 here
            linkJointTypes=[pb.JOINT_REVOLUTE] * len(links),
            linkJointAxis=[link.axis for link in links],
            physicsClientId=self._cid,
        )
        self._register(name, body)
        # Kinematic avatar: switch the default velocity motors off so nothing ever drives the joints.
        indices = list(range(len(links)))
        pb.setJointMotorControlArray(
            body, indices, pb.VELOCITY_CONTROL, forces=[0.0] * len(links), physicsClientId=self._cid
        )

    def close(self) -> None:
        if self._cid >= 0:
            pb.disconnect(self._cid)
            self._cid = -1

    # -- queries and poses ----------------------------------------------------------------------------
    def names(self) -> list[str]:
        return list(self._ids)

    def joints(self, name: str) -> list[JointInfo]:
        body = self._ids[name]
        out = []
        for j in range(pb.getNumJoints(body, physicsClientId=self._cid)):
            info = pb.getJointInfo(body, j, physicsClientId=self._cid)
            out.append(
                JointInfo(
                    j,
                    info[1].decode(),
                    info[2] == pb.JOINT_REVOLUTE,
                    info[8],
                    info[9],
                    info[11],
                    info[10],
                    info[12].decode(),
                )
            )
        return out

    def link_mass(self, name: str, link: int) -> float:
        return pb.getDynamicsInfo(self._ids[name], link, physicsClientId=self._cid)[0]

    def kinematic_tree(self, name: str) -> KinematicTree:
        body = self._ids[name]
        parent, jpos, jrot, axis, ipos, irot = [], [], [], [], [], []
        for j in range(pb.getNumJoints(body, physicsClientId=self._cid)):
            info = pb.getJointInfo(body, j, physicsClientId=self._cid)
            if info[2] not in (pb.JOINT_REVOLUTE, pb.JOINT_FIXED):
                raise ValueError(f"body '{name}' joint {j}: only revolute and fixed joints are supported")
            dyn = pb.getDynamicsInfo(body, j, physicsClientId=self._cid)
            parent.append(info[16])
            jpos.append(info[14])
            jrot.append(_matrix(info[15]))
            axis.append(info[13] if info[2] == pb.JOINT_REVOLUTE else (0.0, 0.0, 0.0))
            ipos.append(dyn[3])
            irot.append(_matrix(dyn[4]))
        return KinematicTree(
            np.array(parent, dtype=np.int64),
            np.array(jpos, dtype=float).reshape(-1, 3),
            np.array(jrot).reshape(-1, 3, 3),
            np.array(axis, dtype=float).reshape(-1, 3),
            np.array(ipos, dtype=float).reshape(-1, 3),
            np.array(irot).reshape(-1, 3, 3),
        )

    def base_pose(self, name: str) -> tuple[Vec3, Quat]:
        """World pose of the base's inertial frame."""
        return pb.getBasePositionAndOrientation(self._ids[name], physicsClientId=self._cid)

    def joint_values(self, name: str) -> np.ndarray:
        """Positions of all joints (0 for fixed ones), by joint index."""
        body = self._ids[name]
        n = pb.getNumJoints(body, physicsClientId=self._cid)
        if n == 0:
            return np.zeros(0)
        return np.array([s[0] for s in pb.getJointStates(body, list(range(n)), physicsClientId=self._cid)])

    def local_inertia(self, name: str, link: int) -> Vec3:
        """Principal moments of inertia of a link about its centre of mass (in its inertial frame)."""
        return pb.getDynamicsInfo(self._ids[name], link, physicsClientId=self._cid)[2]

    def inertial_rotation(self, name: str, link: int) -> np.ndarray:
        """World rotation matrix of a link's inertial frame."""
        state = pb.getLinkState(self._ids[name], link, computeForwardKinematics=True, physicsClientId=self._cid)
        return np.asarray(pb.getMatrixFromQuaternion(state[1])).reshape(3, 3)

    def set_joints(self, name: str, indices: Sequence[int], values: Sequence[Sequence[float]]) -> None:
        """All joint positions of a body in one call; ``values`` is one single-entry list per joint."""
        pb.resetJointStatesMultiDof(self._ids[name], indices, values, physicsClientId=self._cid)

    def set_base_pose(self, name: str, position: Vec3, orientation: Quat) -> None:
        pb.resetBasePositionAndOrientation(self._ids[name], position, orientation, physicsClientId=self._cid)

    def link_pose(self, name: str, link: int) -> tuple[Vec3, Quat]:
        """World pose of a link frame (-1: the base), up to date with the last joint reset."""
        body = self._ids[name]
        if link < 0:
            return pb.getBasePositionAndOrientation(body, physicsClientId=self._cid)
        state = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=self._cid)
        return state[4], state[5]

    def link_com(self, name: str, link: int) -> Vec3:
        """World position of a link's centre of mass."""
        body = self._ids[name]
        if link < 0:
            return pb.getBasePositionAndOrientation(body, physicsClientId=self._cid)[0]
        return pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=self._cid)[0]

    def collision_primitives(self, name: str, link: int) -> list[tuple[str, Vec3, Vec3, Quat]]:
        """The link's collision shapes: (kind, dimensions, position, orientation in the link's inertial frame).

        Dimensions follow PyBullet: sphere (r, r, r), capsule (length, radius, 0) along z, box full extents.
        """
        kinds = {pb.GEOM_SPHERE: "sphere", pb.GEOM_CAPSULE: "capsule", pb.GEOM_BOX: "box"}
        out = []
        for shape in pb.getCollisionShapeData(self._ids[name], link, physicsClientId=self._cid):
            if shape[2] not in kinds:
                raise ValueError(f"body '{name}' link {link}: only sphere, capsule and box shapes are supported")
            out.append((kinds[shape[2]], shape[3], shape[5], shape[6]))
        return out

    def aabbs(self, name: str, links: Sequence[int]) -> list[tuple[Vec3, Vec3]]:
        """World axis-aligned bounding boxes of the given links' collision shapes."""
        body = self._ids[name]
        return [pb.getAABB(body, link, physicsClientId=self._cid) for link in links]

    def closest(self, a: str, link_a: int, b: str, link_b: int, max_distance: float) -> tuple[float, Vec3, Vec3] | None:
        """Signed distance between two links' shapes and the witness points, or None beyond ``max_distance``."""
        points = pb.getClosestPoints(
            self._ids[a], self._ids[b], max_distance, link_a, link_b, physicsClientId=self._cid
        )
        if not points:
            return None
        best = min(points, key=lambda c: c[8])
        return best[8], best[5], best[6]

    def inverse_dynamics(
        self, name: str, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]
    ) -> tuple[float, ...]:
        return pb.calculateInverseDynamics(self._ids[name], list(q), list(qd), list(qdd), physicsClientId=self._cid)

    def inverse_kinematics(
        self, name: str, link: int, position: Vec3, orientation: Quat, iterations: int = 200
    ) -> tuple[float, ...]:
        """Joint angles (all DoF) from the body's current pose; the null-space variant is less accurate."""
        return pb.calculateInverseKinematics(
            self._ids[name],
            link,
            position,
            orientation,
            maxNumIterations=iterations,
            residualThreshold=1e-10,
            physicsClientId=self._cid,
        )

    def set_color(self, name: str, rgba: Sequence[float], link: int = -1) -> None:
        pb.changeVisualShape(self._ids[name], link, rgbaColor=rgba, physicsClientId=self._cid)

    # -- the window -----------------------------------------------------------------------------------
    # What the GUI window adds over the bodies (camera, side panels, debug texts). Without a window (DIRECT)
    # PyBullet accepts these calls and does nothing: the texts come back with id -1 and the camera stays unset.
    def set_camera(self, distance: float, yaw_deg: float, pitch_deg: float, target: Vec3) -> None:
        """Point the window's camera at ``target`` from ``distance`` metres (PyBullet's yaw and pitch)."""
        pb.resetDebugVisualizerCamera(distance, yaw_deg, pitch_deg, target, physicsClientId=self._cid)

    def show_panels(self, visible: bool) -> None:
        """PyBullet's side panels (parameter sliders, synthetic camera views) on or off."""
        pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, int(visible), physicsClientId=self._cid)

    def draw_text(
        self, text: str, position: Vec3, rgb: Sequence[float] = (0.0, 0.0, 0.0), size: float = 1.0, replace: int = -1
    ) -> int:
        """A text in the window at ``position`` (world frame, facing the camera); ``replace``: the id of an
        earlier text to overwrite in place (no flicker, no growing list). Returns the text's id (-1 without
        a window)."""
        return pb.addUserDebugText(
            text,
            position,
            textColorRGB=list(rgb[:3]),
            textSize=size,
            replaceItemUniqueId=replace,
            physicsClientId=self._cid,
        )

    def erase(self, item: int) -> None:
        """Remove a text drawn by :meth:`draw_text`."""
        if item >= 0:
            pb.removeUserDebugItem(item, physicsClientId=self._cid)

    def render(self, width: int, height: int, eye: Vec3, target: Vec3, fov_deg: float = 55.0) -> np.ndarray:
        """An RGB image (height x width x 3, uint8) from PyBullet's software renderer (works in DIRECT)."""
        view = pb.computeViewMatrix(eye, target, (0, 0, 1), physicsClientId=self._cid)
        proj = pb.computeProjectionMatrixFOV(fov_deg, width / height, 0.05, 20.0, physicsClientId=self._cid)
        _, _, rgba, _, _ = pb.getCameraImage(
            width, height, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=self._cid
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
