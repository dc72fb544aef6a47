"""What the GUI window adds to the cell (``--gui``): a camera on the whole cell, station names, and above
every agent what it is doing (and each operator's fatigue in its semaphore colour).

The viewer knows the layout and a *canvas*: anything with the window calls of
:class:`~fatigue_auction.twin.sim.Simulator` (``set_camera``, ``show_panels``, ``draw_text``), the cell's
simulator in a run, a recorder in tests (PyBullet draws nothing without a window). What the agents do comes
as plain :class:`AgentView` records that the master fills each cycle; the viewer never reads the master.

Texts are drawn again only when they change (a new task, a colour, a position moved by more than
``ViewerStyle.move_m``), and then in place (PyBullet's ``replaceItemUniqueId``), so the window does not
flicker and a still cell costs no draw call at all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from fatigue_auction.twin.layout import CellLayout, Vec3

Activity = Literal["idle", "travelling", "working"]
RGB = tuple[float, float, float]

# The semaphore's colours as texts (the balls' colours, darkened a little to read on the light floor).
COLOUR_RGB: dict[str, RGB] = {"green": (0.0, 0.55, 0.0), "orange": (0.9, 0.45, 0.0), "red": (0.85, 0.0, 0.0)}


@dataclass(frozen=True)
class AgentView:
    """One agent as the window shows it, filled by the master once per cycle.

    ``activity``: travelling (a human walking, a robot moving), working at ``station``, or idle (with
    ``queued`` tasks waiting for it). ``task_id``/``task_type``: its running task (None: none). ``fatigue``
    and ``colour`` (green, orange, red): an operator's, None for a robot. ``position``: where the text
    stands on (a human's pelvis, a robot's base).
    """

    id: str
    kind: Literal["human", "robot"]
    activity: Activity
    station: str | None
    task_id: int | None
    task_type: str | None
    fatigue: float | None
    colour: str | None
    position: Vec3
    queued: int = 0


@dataclass(frozen=True)
class CameraView:
    """Arguments of PyBullet's ``resetDebugVisualizerCamera``: the eye is ``distance`` from ``target``
    along (sin yaw cos pitch, -cos yaw cos pitch, -sin pitch) (angles in degrees)."""

    distance: float
    yaw_deg: float
    pitch_deg: float
    target: Vec3

    @property
    def eye(self) -> Vec3:
        y, p = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        d, (tx, ty, tz) = self.distance, self.target
        return (tx + d * math.sin(y) * math.cos(p), ty - d * math.cos(y) * math.cos(p), tz - d * math.sin(p))


@dataclass(frozen=True)
class ViewerStyle:
    """The window's look, as data."""

    # The view cone the framing fits the cell into: PyBullet's window sees 90 degrees high (its camera's
    # frustum is +-near at near) and more across, so a 75-degree cone fits with room to spare.
    fov_deg: float = 75.0
    pitch_deg: float = -35.0  # looking down on the cell
    margin: float = 1.1  # distance x this: a little room around the cell
    head_m: float = 1.9  # height of a standing operator's head, for the extent
    station_lift_m: float = 0.25  # station names this far above the work point
    station_rgb: RGB = (0.1, 0.1, 0.45)
    robot_station_rgb: RGB = (0.35, 0.35, 0.35)
    station_size: float = 1.1
    human_task_lift_m: float = 1.35  # above the pelvis: over the semaphore ball
    human_fatigue_lift_m: float = 1.2
    robot_task_lift_m: float = 1.0  # above the base: over the folded arm
    task_rgb: RGB = (0.05, 0.05, 0.05)
    agent_size: float = 1.3
    move_m: float = 0.05  # a text follows its agent in steps of this (fewer re-draws while walking)


class Canvas(Protocol):
    """The window calls the viewer needs (:class:`~fatigue_auction.twin.sim.Simulator` has them)."""

    def set_camera(self, distance: float, yaw_deg: float, pitch_deg: float, target: Vec3) -> None: ...

    def show_panels(self, visible: bool) -> None: ...

    def draw_text(
        self, text: str, position: Vec3, rgb: Sequence[float] = ..., size: float = ..., replace: int = ...
    ) -> int: ...


def cell_points(layout: CellLayout, style: ViewerStyle = ViewerStyle()) -> list[Vec3]:
    """The points the camera must see: every station (where the operator stands, up to head height, and
    the work point), every robot station's tool point, every robot base."""
    points: list[Vec3] = []
    for st in layout.stations.values():
        points += [(*st.stand, 0.0), (*st.stand, style.head_m), st.reach]
    points += [rs.tool for rs in layout.robot_stations.values()]
    points += layout.robot_bases[: layout.robots]
    return points


def frame_cell(layout: CellLayout, style: ViewerStyle = ViewerStyle()) -> CameraView:
    """A camera that sees the whole cell: aimed at the centre of its extent, from the operators' side
    (looking past them at the robots), far enough that the sphere around every point of
    :func:`cell_points` fits in a cone of ``style.fov_deg``."""
    points = cell_points(layout, style)
    lo = [min(p[k] for p in points) for k in range(3)]
    hi = [max(p[k] for p in points) for k in range(3)]
    x, y, z = ((a + b) / 2 for a, b in zip(lo, hi, strict=True))
    target = (x, y, z)
    radius = max(math.dist(p, target) for p in points)
    # From the robots towards the operators, horizontally: the camera stands behind the people.
    bases = layout.robot_bases[: layout.robots]
    stands = [st.stand for st in layout.stations.values()]
    dx = sum(s[0] for s in stands) / len(stands) - sum(b[0] for b in bases) / len(bases)
    dy = sum(s[1] for s in stands) / len(stands) - sum(b[1] for b in bases) / len(bases)
    if math.hypot(dx, dy) < 1e-9:  # operators around the robots: any side will do
        dx, dy = 0.0, -1.0
    yaw = math.degrees(math.atan2(dx, -dy))  # eye direction (sin yaw, -cos yaw), see CameraView
    distance = style.margin * max(radius, 0.5) / math.sin(math.radians(style.fov_deg) / 2)
    return CameraView(distance, yaw, style.pitch_deg, target)


def station_labels(layout: CellLayout, style: ViewerStyle = ViewerStyle()) -> list[tuple[str, Vec3, RGB]]:
    """One label per station: its name above its work point. The robot's own poses (pick, place, ...) that
    are not also a human station get one too, in grey, so every station an agent's text names is on screen."""
    lift = style.station_lift_m
    labels = [
        (name, (st.reach[0], st.reach[1], st.reach[2] + lift), style.station_rgb)
        for name, st in layout.stations.items()
    ]
    labels += [
        (name, (rs.tool[0], rs.tool[1], rs.tool[2] + lift), style.robot_station_rgb)
        for name, rs in layout.robot_stations.items()
        if name not in layout.stations
    ]
    return labels


def task_text(view: AgentView) -> str:
    """What an agent is doing, in a few words: "human0: fasten #12", "robot1: moving to pick", "idle"."""
    if view.activity == "travelling":
        verb = "walking" if view.kind == "human" else "moving"
        doing = f"{verb} to {view.station}"
        if view.task_id is not None:
            doing += f" ({view.task_type} #{view.task_id})"
    elif view.activity == "working" and view.task_id is not None:
        doing = f"{view.task_type} #{view.task_id}"
    else:
        doing = "idle" + (f" ({view.queued} queued)" if view.queued else "")
    return f"{view.id}: {doing}"


def fatigue_text(view: AgentView) -> tuple[str, RGB] | None:
    """An operator's fatigue and semaphore colour, in that colour ("fatigue 0.31 (orange)"); None for a
    robot."""
    if view.fatigue is None:
        return None
    colour = view.colour or "green"
    return f"fatigue {view.fatigue:.2f} ({colour})", COLOUR_RGB.get(colour, (0.0, 0.0, 0.0))


class Viewer:
    """The window's additions, drawn on ``canvas`` for the cell of ``layout``: :meth:`start` once, then
    :meth:`show` every cycle (or whenever the caller has new records)."""

    def __init__(self, canvas: Canvas, layout: CellLayout, style: ViewerStyle = ViewerStyle()) -> None:
        self.canvas, self.layout, self.style = canvas, layout, style
        self.camera = frame_cell(layout, style)
        # Per text slot ("human0/task", ...): what it shows (text, position, colour) and its id in the window.
        self._drawn: dict[str, tuple[tuple, int]] = {}
        self.draws = 0  # texts drawn or re-drawn by show(), for tests and benchmarks

    def start(self) -> None:
        """Frame the camera on the whole cell, hide PyBullet's side panels (they cover a third of the
        window), and name the stations."""
        c = self.camera
        self.canvas.show_panels(False)
        self.canvas.set_camera(c.distance, c.yaw_deg, c.pitch_deg, c.target)
        for name, position, rgb in station_labels(self.layout, self.style):
            self.canvas.draw_text(name, position, rgb, self.style.station_size)

    def show(self, views: Sequence[AgentView]) -> int:
        """Each agent's texts, re-drawn where they changed; returns how many were drawn."""
        s, drawn = self.style, 0
        for v in views:
            x, y, z = v.position
            if v.kind == "human":
                drawn += self._text(f"{v.id}/task", task_text(v), (x, y, z + s.human_task_lift_m), s.task_rgb)
                fatigue = fatigue_text(v)
                if fatigue is not None:
                    drawn += self._text(f"{v.id}/fatigue", fatigue[0], (x, y, z + s.human_fatigue_lift_m), fatigue[1])
            else:
                drawn += self._text(f"{v.id}/task", task_text(v), (x, y, z + s.robot_task_lift_m), s.task_rgb)
        self.draws += drawn
        return drawn

    def _text(self, slot: str, text: str, position: Vec3, rgb: RGB) -> int:
        step = self.style.move_m
        key = (text, tuple(round(p / step) for p in position), rgb)
        kept = self._drawn.get(slot)
        if kept is not None and kept[0] == key:
            return 0
        item = self.canvas.draw_text(
            text, position, rgb, self.style.agent_size, replace=kept[1] if kept is not None else -1
        )
        self._drawn[slot] = (key, item)
        return 1
