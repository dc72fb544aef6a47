"""What the GUI window adds to the cell (``--gui``): a camera on the whole cell, station names, and above
every agent what it is doing (and each operator's fatigue in its semaphore colour).

The viewer knows the layout and a *canvas*: anything with the window calls of
:class:`~fatigue_auction.twin.sim.Simulator` (``set_camera``, ``show_panels``, ``draw_text``), the cell's
simulator in a run, a recorder in tests (PyBullet draws nothing without a window). What the agents do comes
as plain :class:`AgentView` records that the master fills each cycle; the viewer never reads the master.

The window is modelled as PyBullet draws it (:class:`Projection`: its camera's 90-degree vertical field of view
over the window's pixels, texts of a fixed pixel size whatever their depth, anchored at their left end on the
baseline), so the layout is computed in the window's pixels: the camera is framed so that the cell fills the
window (:func:`frame_cell`), and every text is placed where its box overlaps no other (:func:`place`): the
station names once, each agent's texts next to the agent every cycle (kept where they are while that spot
stays free, so they do not hop about).

Texts are drawn again only when they change (a new task, a colour, a position moved by more than
``ViewerStyle.move_px`` in the window), and then in place (PyBullet's ``replaceItemUniqueId``), so the window does not
flicker and a still cell costs no draw call at all.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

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


def _vec3(v: np.ndarray) -> Vec3:
    return float(v[0]), float(v[1]), float(v[2])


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

    # PyBullet's window: 1024 x 768 pixels unless told otherwise, its camera 90 degrees high (its projection's
    # frustum is +-near at near) and as wide as the window's aspect ratio makes it.
    window_px: tuple[int, int] = (1024, 768)
    fov_y_deg: float = 90.0
    pitch_deg: float = -65.0  # looking down on the cell
    fill: float = 0.86  # the cell spans this share of the window's width or height, whichever binds first,
    near_m: float = 1.2  # unless a point of it would then be nearer the eye than this
    head_m: float = 1.9  # height of a standing operator's head, for the extent
    # A text of n characters at size s is about char_px * s * n pixels wide (PyBullet's font averages 6.2
    # for lower-case text, 8 for capitals) and line_px * s high above its baseline.
    char_px: float = 7.2
    line_px: float = 13.0
    gap_px: float = 4.0  # between a text and its anchor, and between two texts
    station_lift_m: float = 0.05  # station names are anchored this far above the work point
    station_rgb: RGB = (0.1, 0.1, 0.45)
    robot_station_rgb: RGB = (0.35, 0.35, 0.35)
    station_size: float = 1.1
    # An operator's texts are anchored this far above the pelvis: at the semaphore ball over the head (the
    # cell draws it 0.35 m over the head's centre); a robot's over its base, at the folded arm. No text
    # covers an agent's anchor, within anchor_px of it: the ball stays in sight.
    human_anchor_m: float = 1.0
    robot_anchor_m: float = 0.55
    anchor_px: float = 22.0  # the ball (0.07 m) seen from 1.2 m: 22 px
    task_rgb: RGB = (0.05, 0.05, 0.05)
    agent_size: float = 1.0
    move_px: float = 6.0  # a text follows its agent in steps of this (fewer re-draws while walking)
    # Texts stand this far in front of the eye, nearer than any point of the cell (near_m), so that no body
    # hides them; on screen they are where their pixels say (a text's size does not depend on its depth).
    text_depth_m: float = 1.0


FRAME_STEPS = 1000  # at most, in frame_cell (a few hundred do: see tests/twin/test_viewer.py)
Box = tuple[float, float, float, float]  # a text's extent in the window: left, top, right, bottom (pixels)


@dataclass(frozen=True)
class Projection:
    """Where a point of the world lands in the window of ``camera`` (pixels from the top left), as PyBullet's
    window camera projects it, and back."""

    camera: CameraView
    style: ViewerStyle = ViewerStyle()

    @property
    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's forward, right and up unit vectors (world frame)."""
        forward = np.subtract(self.camera.target, self.camera.eye)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, (0.0, 0.0, 1.0))
        right /= np.linalg.norm(right)
        return forward, right, np.cross(right, forward)

    @property
    def tangents(self) -> tuple[float, float]:
        """tan of half the field of view across and up."""
        w, h = self.style.window_px
        ty = math.tan(math.radians(self.style.fov_y_deg) / 2)
        return ty * w / h, ty

    def to_screen(self, point: Sequence[float]) -> tuple[float, float, float]:
        """The pixel (x right, y down) of ``point`` and its depth along the view (metres in front of the eye)."""
        forward, right, up = self.basis
        rel = np.subtract(point, self.camera.eye)
        depth = float(rel @ forward)
        tx, ty = self.tangents
        w, h = self.style.window_px
        return (
            (1 + float(rel @ right) / (depth * tx)) * w / 2,
            (1 - float(rel @ up) / (depth * ty)) * h / 2,
            depth,
        )

    def to_world(self, x: float, y: float, depth: float) -> Vec3:
        """The point at ``depth`` in front of the eye that lands on pixel (x, y)."""
        forward, right, up = self.basis
        tx, ty = self.tangents
        w, h = self.style.window_px
        p = (
            np.asarray(self.camera.eye)
            + depth * forward
            + right * ((2 * x / w - 1) * depth * tx)
            + up * ((1 - 2 * y / h) * depth * ty)
        )
        return (float(p[0]), float(p[1]), float(p[2]))


def text_size_px(lines: Sequence[str], size: float, style: ViewerStyle = ViewerStyle()) -> tuple[float, float]:
    """Width and height in pixels of a block of ``lines`` drawn at ``size``."""
    return style.char_px * size * max(map(len, lines)), style.line_px * size * len(lines)


def overlap(a: Box, b: Box) -> float:
    """The area two boxes share (0 when they do not touch)."""
    return max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))


Spot = tuple[int, int]  # a text's place around its anchor: its centre at (i w / 4, j h / 2) from the anchor
_SPOTS: list[Spot] = [(i, j) for j in range(-9, 8) for i in range(-8, 9)]


def _box(anchor: tuple[float, float], w: float, h: float, spot: Spot) -> Box:
    cx, cy = anchor[0] + spot[0] * w / 4, anchor[1] + spot[1] * h / 2
    return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


def _reach(anchor: tuple[float, float], box: Box) -> float:
    """How far the box is from the anchor (0 when it covers it)."""
    dx = max(box[0] - anchor[0], 0.0, anchor[0] - box[2])
    dy = max(box[1] - anchor[1], 0.0, anchor[1] - box[3])
    return math.hypot(dx, dy)


@functools.lru_cache(maxsize=256)
def _order(w: float, h: float) -> tuple[Spot, ...]:
    """The spots of a w x h text nearest its anchor first (above it before below or beside it at the same
    distance, centred before off to a side); the same around every anchor."""

    def key(sp: Spot) -> tuple[float, int, int, Spot]:
        reach = _reach((0.0, 0.0), _box((0.0, 0.0), w, h, sp))
        return (reach + (sp[1] >= 0) * h / 2, abs(sp[0]), abs(sp[1]), sp)

    return tuple(sorted(_SPOTS, key=key))


def place(
    anchor: tuple[float, float],
    w: float,
    h: float,
    taken: Sequence[Box],
    style: ViewerStyle = ViewerStyle(),
    prefer: Spot | None = None,
) -> tuple[Box, Spot]:
    """The box of a w x h text next to ``anchor`` (pixels) that overlaps none of ``taken``, leaves the anchor
    itself visible and stays in the window, and its spot: ``prefer`` (the spot it had) while that is still
    free, else the free spot nearest the anchor (above it before below or beside it at the same distance), else
    the spot that overlaps least."""
    W, H = style.window_px
    g = style.gap_px

    def cost(box: Box) -> float:
        padded = (box[0] - g / 2, box[1] - g / 2, box[2] + g / 2, box[3] + g / 2)
        outside = max(0.0, w * h - overlap(box, (0.0, 0.0, W, H)) - 1e-6)  # (less the rounding of the product)
        return sum(overlap(padded, t) for t in taken) + outside

    def free(spot: Spot) -> bool:
        box = _box(anchor, w, h, spot)
        return _reach(anchor, box) >= g and cost(box) == 0

    if prefer is not None and free(prefer):
        return _box(anchor, w, h, prefer), prefer
    order = _order(w, h)
    for spot in order:
        if free(spot):
            return _box(anchor, w, h, spot), spot
    spot = min(order, key=lambda sp: cost(_box(anchor, w, h, sp)))
    return _box(anchor, w, h, spot), spot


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
    """A camera that fills the window with the cell: from the operators' side (looking past them at the robots),
    pitched down by ``style.pitch_deg``, aimed so that the points of :func:`cell_points` are centred in the
    window and span ``style.fill`` of its width or height, whichever binds first (found by a few fixed-point
    steps of the exact projection: the window is wider than high, and the cell is far from a sphere)."""
    points = cell_points(layout, style)
    lo = [min(p[k] for p in points) for k in range(3)]
    hi = [max(p[k] for p in points) for k in range(3)]
    target = np.array([(a + b) / 2 for a, b in zip(lo, hi, strict=True)])
    # From the robots towards the operators, horizontally: the camera stands behind the people.
    bases = layout.robot_bases[: layout.robots]
    stands = [st.stand for st in layout.stations.values()]
    dx = sum(s[0] for s in stands) / len(stands) - sum(b[0] for b in bases) / len(bases)
    dy = sum(s[1] for s in stands) / len(stands) - sum(b[1] for b in bases) / len(bases)
    if math.hypot(dx, dy) < 1e-9:  # operators around the robots: any side will do
        dx, dy = 0.0, -1.0
    yaw = math.degrees(math.atan2(dx, -dy))  # eye direction (sin yaw, -cos yaw), see CameraView
    radius = max([0.5, *(math.dist(p, target) for p in points)])
    distance = 4.0 * radius  # far enough to start from: every point well in front of the eye
    w, h = style.window_px
    for _ in range(FRAME_STEPS):
        view = Projection(CameraView(distance, yaw, style.pitch_deg, _vec3(target)), style)
        screen = [view.to_screen(p) for p in points]
        xs, ys = [q[0] for q in screen], [q[1] for q in screen]
        # The larger span as a share of the window over the share wanted, and the centre's offset in pixels.
        span = max((max(xs) - min(xs)) / w, (max(ys) - min(ys)) / h) / style.fill
        cx, cy = (max(xs) + min(xs)) / 2 - w / 2, (max(ys) + min(ys)) / 2 - h / 2
        near = min(q[2] for q in screen)
        centred = abs(cx) < 0.05 and abs(cy) < 0.05
        if centred and (abs(span - 1) < 1e-4 or (span < 1 and abs(near - style.near_m) < 1e-4)):
            break
        # Half steps: a pixel's offset is moved back at the depth of the nearest point (where a shift moves
        # the picture most), and the distance scaled by the span's square root, so that near points cannot
        # make the steps overshoot. No point nearer the eye than near_m: with PyBullet's 90-degree camera,
        # filling the window from closer would blow up whatever stands nearest (an operator's head).
        _, right, up = view.basis
        tx, ty = view.tangents
        target = target + 0.5 * (right * (2 * cx / w * near * tx) - up * (2 * cy / h * near * ty))
        distance = max(distance * math.sqrt(span), distance + 0.5 * (style.near_m - near))
    return CameraView(distance, yaw, style.pitch_deg, _vec3(target))


def station_anchors(layout: CellLayout, style: ViewerStyle = ViewerStyle()) -> list[tuple[str, Vec3, RGB]]:
    """One label per station: its name, the point it names (just above its work point) and its colour. The
    robot's own poses (pick, place, ...) that are not also a human station get one too, in grey, so every
    station an agent's text names is on screen (a hand-over point by the human station it serves)."""
    lift = style.station_lift_m
    labels = [
        (name, (st.reach[0], st.reach[1], st.reach[2] + lift), style.station_rgb)
        for name, st in layout.stations.items()
    ]
    # (A hand-over point of joint work has none: it lies a hand's breadth from its human station, whose label
    # names it, and a label of its own would crowd that station's.)
    handovers = set(layout.handovers.values())
    labels += [
        (name, (rs.tool[0], rs.tool[1], rs.tool[2] + lift), style.robot_station_rgb)
        for name, rs in layout.robot_stations.items()
        if name not in layout.stations and name not in handovers
    ]
    return labels


def station_labels(
    layout: CellLayout, style: ViewerStyle = ViewerStyle(), camera: CameraView | None = None
) -> list[tuple[str, Vec3, RGB]]:
    """The station labels as drawn: each name at the world point where its text, placed by :func:`place` in the
    window of ``camera`` (default: :func:`frame_cell`'s), overlaps no other label and no station's point."""
    view = Projection(camera or frame_cell(layout, style), style)
    anchors = station_anchors(layout, style)
    # The points named stay visible: no label covers another station's anchor.
    dots = [_dot(view.to_screen(a)[:2], style) for _, a, _ in anchors]
    taken: list[Box] = []
    out = []
    for name, anchor, rgb in anchors:
        x, y, _ = view.to_screen(anchor)
        w, h = text_size_px([name], style.station_size, style)
        box, _ = place((x, y), w, h, taken + dots, style)
        taken.append(box)
        out.append((name, view.to_world(box[0], box[3], style.text_depth_m), rgb))
    return out


def _dot(xy: tuple[float, float], style: ViewerStyle) -> Box:
    r = style.gap_px
    return (xy[0] - r, xy[1] - r, xy[0] + r, xy[1] + r)


def label_box(text: str, position: Vec3, size: float, view: Projection) -> Box:
    """The window box of one line of ``text`` drawn at world ``position`` (PyBullet anchors a text at the left
    end of its baseline)."""
    x, y, _ = view.to_screen(position)
    w, h = text_size_px([text], size, view.style)
    return (x, y - h, x + w, y)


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
        self.projection = Projection(self.camera, style)
        self.labels = station_labels(layout, style, self.camera)
        self._label_boxes = [label_box(n, pos, style.station_size, self.projection) for n, pos, _ in self.labels]
        # Per text slot ("human0/task", ...): what it shows (text, position, colour) and its id in the window.
        self._drawn: dict[str, tuple[tuple, int]] = {}
        self._spots: dict[str, tuple[Spot, float]] = {}  # per agent: the spot its texts took last, and its width
        self.draws = 0  # texts drawn or re-drawn by show(), for tests and benchmarks

    def start(self) -> None:
        """Frame the camera on the whole cell, hide PyBullet's side panels (they cover a third of the
        window), and name the stations."""
        c = self.camera
        self.canvas.show_panels(False)
        self.canvas.set_camera(c.distance, c.yaw_deg, c.pitch_deg, c.target)
        for name, position, rgb in self.labels:
            self.canvas.draw_text(name, position, rgb, self.style.station_size)

    def anchor(self, view: AgentView) -> Vec3:
        """The world point an agent's texts stand next to: an operator's head, a robot's folded arm."""
        x, y, z = view.position
        lift = self.style.human_anchor_m if view.kind == "human" else self.style.robot_anchor_m
        return (x, y, z + lift)

    def layout_texts(self, views: Sequence[AgentView]) -> dict[str, list[tuple[str, tuple[float, float], RGB]]]:
        """Per agent, its lines (text, pixel of the line's start on its baseline, colour), top first: the task,
        and an operator's fatigue below it, as one block next to the agent that overlaps no station label and
        no other agent's block."""
        s, view = self.style, self.projection
        anchors = {v.id: view.to_screen(self.anchor(v))[:2] for v in views}
        r = s.anchor_px
        taken = list(self._label_boxes) + [(x - r, y - r, x + r, y + r) for x, y in anchors.values()]
        out = {}
        for v in views:
            lines = [(task_text(v), s.task_rgb)]
            fatigue = fatigue_text(v)
            if fatigue is not None:
                lines.append(fatigue)
            x, y = anchors[v.id]
            w, h = text_size_px([t for t, _ in lines], s.agent_size, s)
            # The spot it had around its anchor, moved with the agent, while that is still free (a text that
            # hops about is hard to follow), as wide as it was if that is wider (so that a shorter line does
            # not move the lines that stay); else a new spot.
            kept = self._spots.get(v.id)
            box, spot = place((x, y), max(w, kept[1]) if kept else w, h, taken, s, prefer=kept[0] if kept else None)
            if kept is None or spot != kept[0]:
                box, spot = place((x, y), w, h, taken, s, prefer=kept[0] if kept else None)
            self._spots[v.id] = (spot, box[2] - box[0])
            taken.append(box)
            line_h = h / len(lines)
            out[v.id] = [(text, (box[0], box[1] + (k + 1) * line_h), rgb) for k, (text, rgb) in enumerate(lines)]
        return out

    def show(self, views: Sequence[AgentView]) -> int:
        """Each agent's texts, re-drawn where they changed; returns how many were drawn."""
        drawn, placed = 0, self.layout_texts(views)
        for v in views:
            for slot, (text, pixel, rgb) in zip(("task", "fatigue")[: len(placed[v.id])], placed[v.id], strict=True):
                drawn += self._text(f"{v.id}/{slot}", text, pixel, rgb)
        self.draws += drawn
        return drawn

    def _text(self, slot: str, text: str, pixel: tuple[float, float], rgb: RGB) -> int:
        step = self.style.move_px
        key = (text, (round(pixel[0] / step), round(pixel[1] / step)), rgb)
        kept = self._drawn.get(slot)
        if kept is not None and kept[0] == key:
            return 0
        position = self.projection.to_world(*pixel, self.style.text_depth_m)
        item = self.canvas.draw_text(
            text, position, rgb, self.style.agent_size, replace=kept[1] if kept is not None else -1
        )
        self._drawn[slot] = (key, item)
        return 1
