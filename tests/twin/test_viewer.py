"""Watching a run (--gui): the viewer's camera, labels and texts, and the pacer.

PyBullet draws nothing without a window (in DIRECT its debug texts come back with id -1 and the camera call
does nothing), so the viewer draws on a recording canvas here; the camera's geometry is checked against
PyBullet's own view matrix.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pybullet as pb
import pytest

from fatigue_auction.twin.cell.viewer import (
    AgentView,
    CameraView,
    Projection,
    Viewer,
    ViewerStyle,
    cell_points,
    fatigue_text,
    frame_cell,
    label_box,
    overlap,
    station_anchors,
    station_labels,
    task_text,
)
from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.pacer import Pacer
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.semaphore import COLOURS


class Recorder:
    """A canvas that records the window calls; texts get ids 1, 2, ... (a re-draw keeps its id)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self._ids = 0

    def set_camera(self, distance, yaw_deg, pitch_deg, target) -> None:
        self.calls.append(("camera", distance, yaw_deg, pitch_deg, tuple(target)))

    def show_panels(self, visible) -> None:
        self.calls.append(("panels", visible))

    def draw_text(self, text, position, rgb=(0.0, 0.0, 0.0), size=1.0, replace=-1) -> int:
        self.calls.append(("text", text, tuple(position), tuple(rgb), replace))
        if replace >= 0:
            return replace
        self._ids += 1
        return self._ids

    def texts(self) -> list[tuple]:
        return [c for c in self.calls if c[0] == "text"]


@pytest.fixture(scope="module", params=["paper", "cell_2x2"])
def layout(request) -> CellLayout:
    return CellLayout.from_scenario(load_scenario(None if request.param == "paper" else request.param))


# ---------------------------------------------------------------------------------------------- the camera


def _camera_coordinates(view: CameraView, points) -> tuple[np.ndarray, np.ndarray]:
    """The points in the camera's frame as PyBullet computes it (OpenGL: the camera looks along -z), and the
    eye."""
    cid = pb.connect(pb.DIRECT)
    try:
        matrix = pb.computeViewMatrixFromYawPitchRoll(
            view.target, view.distance, view.yaw_deg, view.pitch_deg, 0, 2, physicsClientId=cid
        )
    finally:
        pb.disconnect(cid)
    v = np.asarray(matrix).reshape(4, 4).T  # PyBullet's matrices are column-major
    homogeneous = np.c_[np.asarray(points, dtype=float), np.ones(len(points))]
    return (v @ homogeneous.T).T[:, :3], np.linalg.inv(v)[:3, 3]


def _pybullet_pixels(view: CameraView, style: ViewerStyle, points) -> np.ndarray:
    """The points' pixels in PyBullet's window as PyBullet's own matrices put them (its window camera: the view
    of resetDebugVisualizerCamera, a 90-degree vertical field of view at the window's aspect)."""
    cid = pb.connect(pb.DIRECT)
    try:
        v = pb.computeViewMatrixFromYawPitchRoll(
            view.target, view.distance, view.yaw_deg, view.pitch_deg, 0, 2, physicsClientId=cid
        )
        w, h = style.window_px
        p = pb.computeProjectionMatrixFOV(style.fov_y_deg, w / h, 0.01, 100.0, physicsClientId=cid)
    finally:
        pb.disconnect(cid)
    m = np.asarray(p).reshape(4, 4).T @ np.asarray(v).reshape(4, 4).T  # column-major, both
    clip = (m @ np.c_[np.asarray(points, dtype=float), np.ones(len(points))].T).T
    ndc = clip[:, :3] / clip[:, 3:]
    return np.c_[(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h]


def test_the_projection_is_pybullets_window_camera(layout):
    style = ViewerStyle()
    view = frame_cell(layout, style)
    points = cell_points(layout, style)
    _, eye = _camera_coordinates(view, points)
    assert np.allclose(eye, view.eye, atol=1e-5)  # CameraView's eye follows PyBullet's convention
    projection = Projection(view, style)
    ours = np.array([projection.to_screen(p)[:2] for p in points])
    assert np.allclose(ours, _pybullet_pixels(view, style, points), atol=1e-6)
    for p in points:  # and back, at the point's depth
        assert np.allclose(projection.to_world(*projection.to_screen(p)), p, atol=1e-9)


def test_the_cell_fills_the_window_from_the_operators_side(layout):
    style = ViewerStyle()
    view = frame_cell(layout, style)
    pixels = np.array([Projection(view, style).to_screen(p) for p in cell_points(layout, style)])
    w, h = style.window_px
    x, y, depth = pixels[:, 0], pixels[:, 1], pixels[:, 2]
    assert ((x > 0) & (x < w) & (y > 0) & (y < h)).all() and (depth > 0).all()  # all seen
    assert abs((x.max() + x.min()) / 2 - w / 2) < 0.1 and abs((y.max() + y.min()) / 2 - h / 2) < 0.1  # centred
    span = max((x.max() - x.min()) / w, (y.max() - y.min()) / h)
    # As much as the fill asks, unless that would bring a point nearer the eye than near_m (PyBullet's 90-degree
    # camera from that close blows up what stands nearest): then exactly near_m. The old framing (a sphere
    # round the cell in a 75-degree cone) gave 0.45 (study) and 0.38 (shift) of the width.
    assert span == pytest.approx(style.fill, abs=1e-3) or depth.min() == pytest.approx(style.near_m, abs=1e-3)
    assert span > 0.6 and depth.min() >= style.near_m - 1e-3
    assert view.pitch_deg < 0  # looking down on the cell
    # From the operators' side: the eye is nearer the stations than the robots.
    stands = np.mean([st.stand for st in layout.stations.values()], axis=0)
    bases = np.mean([b[:2] for b in layout.robot_bases[: layout.robots]], axis=0)
    assert math.dist(view.eye[:2], stands) < math.dist(view.eye[:2], bases)


@pytest.fixture(scope="module", params=["paper", "shift"])
def study_and_shift(request) -> CellLayout:
    return CellLayout.from_scenario(load_scenario(None if request.param == "paper" else request.param))


def test_station_labels_do_not_overlap_and_stand_by_their_stations(study_and_shift):
    """The label boxes as the window shows them (each text's projected start and its extent at its size): no two
    overlap, none covers a station's point, all are in the window, each next to the point it names. With the
    placement before this test (every name 0.25 m above its work point, the old framing) the study's cell had
    7 overlapping pairs (material_delivery / tray_loading, part_transfer / quality_inspection, pick / fasten,
    ...) and the shift's 4 (pick under part_transfer and quality_inspection, fasten under packaging)."""
    layout, style = study_and_shift, ViewerStyle()
    view = Projection(frame_cell(layout, style), style)
    anchors = {name: view.to_screen(a)[:2] for name, a, _ in station_anchors(layout, style)}
    boxes = {
        name: label_box(name, position, style.station_size, view) for name, position, _ in station_labels(layout, style)
    }
    assert list(boxes) == list(anchors)  # every station named once
    names = list(boxes)
    w, h = style.window_px
    for i, a in enumerate(names):
        box = boxes[a]
        assert box[0] >= 0 and box[2] <= w and box[1] >= 0 and box[3] <= h, a
        for b in names[i + 1 :]:
            assert overlap(box, boxes[b]) == 0, (a, b)
        for b, (x, y) in anchors.items():
            assert not (box[0] <= x <= box[2] and box[1] <= y <= box[3]), (a, "covers", b)
        x, y = anchors[a]
        reach = math.hypot(max(box[0] - x, 0, x - box[2]), max(box[1] - y, 0, y - box[3]))
        assert reach <= 2 * style.line_px * style.station_size, a  # next to its station


def test_start_frames_the_camera_hides_the_panels_and_names_every_station(layout):
    canvas = Recorder()
    viewer = Viewer(canvas, layout)
    viewer.start()
    c = viewer.camera
    assert ("panels", False) in canvas.calls
    assert ("camera", c.distance, c.yaw_deg, c.pitch_deg, c.target) in canvas.calls
    labels = {text: position for _, text, position, _, _ in canvas.texts()}
    assert len(canvas.texts()) == len(labels)  # one label per name
    robot_only = set(layout.robot_stations) - set(layout.stations)
    assert set(labels) == set(layout.stations) | robot_only
    assert [(n, p) for n, p, _ in station_labels(layout)] == list(labels.items())
    for position in labels.values():  # in front of the whole cell, so that no body hides a text
        assert viewer.projection.to_screen(position)[2] == pytest.approx(ViewerStyle().text_depth_m)
    assert ViewerStyle().text_depth_m < ViewerStyle().near_m


def test_in_direct_mode_the_window_calls_do_nothing_and_the_viewer_runs():
    """What PyBullet does without a window: texts come back with id -1, the camera and the panels are
    accepted and ignored; the viewer runs on the real simulator all the same."""
    from fatigue_auction.twin.sim import Simulator

    sim = Simulator()
    try:
        assert sim.draw_text("label", (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)) == -1
        assert sim.draw_text("again", (0.0, 0.0, 1.0), replace=-1) == -1
        sim.set_camera(3.0, 45.0, -30.0, (0.0, 0.0, 0.5))
        sim.show_panels(False)
        sim.erase(-1)
        layout = CellLayout.from_scenario(load_scenario())
        viewer = Viewer(sim, layout)
        viewer.start()
        assert viewer.show([_view(activity="working", task_id=1, task_type="packaging")]) == 2
        assert viewer.show([_view(activity="working", task_id=1, task_type="packaging")]) == 0
    finally:
        sim.close()


# ---------------------------------------------------------------------------------------------- the texts


def _view(**kw) -> AgentView:
    base = dict(
        id="human0",
        kind="human",
        activity="idle",
        station="packaging",
        task_id=None,
        task_type=None,
        fatigue=0.31,
        colour="orange",
        position=(1.0, 1.0, 0.95),
    )
    return AgentView(**(base | kw))


def test_what_each_agent_is_doing():
    working = _view(activity="working", task_id=12, task_type="fasten")
    assert task_text(working) == "human0: fasten #12"
    walking = _view(activity="travelling", station="quality_inspection", task_id=7, task_type="inspect")
    assert task_text(walking) == "human0: walking to quality_inspection (inspect #7)"
    idle_robot = _view(id="robot1", kind="robot", fatigue=None, colour=None, station="home")
    assert task_text(idle_robot) == "robot1: idle"
    assert task_text(_view(id="robot1", kind="robot", queued=2)) == "robot1: idle (2 queued)"
    moving = _view(
        id="robot1",
        kind="robot",
        activity="travelling",
        station="pick",
        task_id=3,
        task_type="pick",
        fatigue=None,
        colour=None,
    )
    assert task_text(moving) == "robot1: moving to pick (pick #3)"
    parking = _view(id="robot0", kind="robot", activity="travelling", station="home", fatigue=None, colour=None)
    assert task_text(parking) == "robot0: moving to home"
    text, rgb = fatigue_text(working)
    assert text == "fatigue 0.31 (orange)" and rgb[0] > rgb[1] > rgb[2]  # orange
    assert fatigue_text(idle_robot) is None


def test_texts_are_drawn_again_only_when_they_change():
    layout = CellLayout.from_scenario(load_scenario())
    canvas = Recorder()
    viewer = Viewer(canvas, layout)
    viewer.start()
    labels = len(canvas.texts())
    human = _view(activity="working", task_id=12, task_type="fasten")
    robot = _view(id="robot0", kind="robot", fatigue=None, colour=None, position=(0.0, 0.0, 0.75))
    assert viewer.show([human, robot]) == 3  # human: task and fatigue; robot: task
    first = canvas.texts()[labels:]
    assert all(replace == -1 for *_, replace in first)  # new texts
    for _ in range(5):
        assert viewer.show([human, robot]) == 0  # nothing changed: no call at all
    assert len(canvas.texts()) == labels + 3
    # The robot starts moving: only its text is drawn again, in place.
    robot_id = next(i + 1 for i, call in enumerate(canvas.texts()) if call[1] == "robot0: idle")
    moving = _view(
        id="robot0",
        kind="robot",
        activity="travelling",
        station="pick",
        task_id=3,
        task_type="pick",
        fatigue=None,
        colour=None,
        position=(0.0, 0.0, 0.75),
    )
    assert viewer.show([human, moving]) == 1
    call = canvas.texts()[-1]
    assert call[1] == "robot0: moving to pick (pick #3)" and call[4] == robot_id
    # The fatigue crosses into red: the fatigue text alone, in red.
    tired = _view(activity="working", task_id=12, task_type="fasten", fatigue=0.81, colour="red")
    assert viewer.show([tired, moving]) == 1
    assert canvas.texts()[-1][1] == "fatigue 0.81 (red)"
    # A walking human's texts follow it, in steps of move_px (not on every millimetre).
    walk = [_view(activity="travelling", station="packaging", position=(1.0 + 0.001 * k, 1.0, 0.95)) for k in range(10)]
    drawn = sum(viewer.show([w, moving]) for w in walk)
    assert 2 <= drawn <= 4  # the new text and colour once, then at most one step of 6 px in 1 cm
    assert viewer.draws == 3 + 1 + 1 + drawn


def _line_boxes(viewer: Viewer, placed) -> dict[str, list[tuple[float, float, float, float]]]:
    """Each agent's lines as window boxes (a line starts at its pixel, on its baseline)."""
    s = viewer.style
    return {
        agent: [
            (x, y - s.line_px * s.agent_size, x + s.char_px * s.agent_size * len(text), y) for text, (x, y), _ in lines
        ]
        for agent, lines in placed.items()
    }


def _crowd(layout: CellLayout) -> list[AgentView]:
    """Every operator shoulder to shoulder at the first station (30 cm apart), each on its way somewhere with a
    long text, and every robot at its base: the crowd whose texts overlapped when each was drawn at a fixed
    height over its agent."""
    stand = next(iter(layout.stations.values())).stand
    humans = [
        _view(
            id=f"human{k}",
            activity="travelling",
            station="quality_inspection",
            task_id=10 + k,
            task_type="station_3",
            position=(stand[0] + 0.3 * k, stand[1], 0.95),
        )
        for k in range(layout.humans)
    ]
    robots = [
        _view(id=f"robot{k}", kind="robot", fatigue=None, colour=None, position=tuple(layout.robot_bases[k]))
        for k in range(layout.robots)
    ]
    return humans + robots


def test_each_agents_texts_stay_next_to_it_and_clear_of_every_other_text(study_and_shift):
    layout = study_and_shift
    viewer = Viewer(Recorder(), layout)
    crowd = _crowd(layout)
    boxes = _line_boxes(viewer, viewer.layout_texts(crowd))
    labels = [label_box(n, p, viewer.style.station_size, viewer.projection) for n, p, _ in viewer.labels]
    line = viewer.style.line_px * viewer.style.agent_size
    balls = [viewer.projection.to_screen(viewer.anchor(v))[:2] for v in crowd]  # the semaphore balls, the arms
    for v in crowd:
        mine = boxes[v.id]
        for x, y in balls:  # every agent's anchor stays in sight
            assert not any(b[0] <= x <= b[2] and b[1] <= y <= b[3] for b in mine), v.id
        assert len(mine) == (2 if v.kind == "human" else 1)
        others = [b for agent, bs in boxes.items() if agent != v.id for b in bs]
        for box in mine:
            assert all(overlap(box, o) == 0 for o in others + labels), v.id
        # Next to the agent: the block's nearest edge within five lines of the agent's anchor (its head).
        x, y, _ = viewer.projection.to_screen(viewer.anchor(v))
        block = (min(b[0] for b in mine), min(b[1] for b in mine), max(b[2] for b in mine), max(b[3] for b in mine))
        reach = math.hypot(max(block[0] - x, 0, x - block[2]), max(block[1] - y, 0, y - block[3]))
        assert reach <= 5 * line, (v.id, reach)
    # A step of 1 cm keeps every text where it was, beside its agent: no text hops to another side.
    moved = [dataclasses.replace(v, position=(v.position[0] + 0.01, *v.position[1:])) for v in crowd]
    again = _line_boxes(viewer, viewer.layout_texts(moved))
    for agent, mine in boxes.items():
        assert all(math.dist(a[:2], b[:2]) < 6 for a, b in zip(mine, again[agent], strict=True)), agent


# ---------------------------------------------------------------------------------------------- the pacer


class FakeClock:
    """A wall clock that sleeps by moving on (``overshoot``: what a real sleep adds)."""

    def __init__(self, overshoot: float = 0.0) -> None:
        self.now, self.overshoot, self.sleeps = 100.0, overshoot, []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        assert s > 0
        self.sleeps.append(s)
        self.now += s + self.overshoot


def test_real_time_sleeps_until_the_wall_clock_catches_up():
    clock = FakeClock()
    pacer = Pacer(1.0, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    clock.now += 0.02  # the cycle took 20 ms of wall time
    assert pacer.pace(0.1) == pytest.approx(0.08)
    assert clock.now == pytest.approx(100.1)


def test_speed_ten_plays_ten_times_faster():
    clock = FakeClock()
    pacer = Pacer(10.0, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    pacer.pace(1.0)
    assert clock.now == pytest.approx(100.1)
    pacer.pace(60.0)  # a still span crossed at once: the pace holds over it
    assert clock.now == pytest.approx(106.0)


def test_behind_schedule_it_never_sleeps():
    clock = FakeClock()
    pacer = Pacer(1.0, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    clock.now += 0.5
    assert pacer.pace(0.1) == 0 and pacer.pace(0.4) == 0
    assert clock.sleeps == []
    assert pacer.pace(0.6) == pytest.approx(0.1)  # caught up: paced again, against the start


def test_no_drift_over_many_cycles():
    clock = FakeClock(overshoot=0.002)  # each sleep wakes 2 ms late
    pacer = Pacer(2.0, clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    h = 0.1
    for k in range(1, 10001):
        clock.now += 0.01  # the cycle's own work
        pacer.pace(k * h)
    # 1000 simulated seconds at x2: 500 s of wall time, late by one overshoot at most (not 10000 of them).
    assert clock.now - 100.0 == pytest.approx(500.0, abs=0.0021)


def test_the_first_pace_anchors_and_unpaced_speeds_never_sleep():
    clock = FakeClock()
    pacer = Pacer(1.0, clock=clock, sleep=clock.sleep)
    assert pacer.pace(0.1) == 0  # anchors: the set-up before the first cycle is not made up for
    clock.now += 0.01
    assert pacer.pace(0.2) == pytest.approx(0.09)
    for speed in (0, math.inf):
        fast = Pacer(speed, clock=clock, sleep=clock.sleep)
        assert not fast.paced
        assert all(fast.pace(t) == 0 for t in (0.0, 10.0, 1e6))
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match="gui speed"):
            Pacer(bad)


def test_episode_options_check_the_gui_speed():
    assert EpisodeOptions(gui=True).gui_speed == 1.0
    assert EpisodeOptions(gui=True, gui_speed=math.inf).gui_speed == math.inf
    for bad in (0.0, -2.0, math.nan):
        with pytest.raises(ValueError, match="gui_speed"):
            EpisodeOptions(gui=True, gui_speed=bad)


# ---------------------------------------------------------------------------------------------- an episode

CYCLES = 300


def test_a_watched_episode_shows_the_masters_state(monkeypatch):
    """An episode with ``gui`` on, its cell in DIRECT mode and its viewer on a recorder: every cycle the viewer
    gets one record per agent that says what the master's state says, and the pacer the cycle's end."""
    from fatigue_auction.twin import cell as cell_package
    from fatigue_auction.twin import pacer as pacer_module
    from fatigue_auction.twin import watch as watch_module
    from fatigue_auction.twin.cell import viewer as viewer_module

    real_cell = cell_package.Cell
    monkeypatch.setattr(cell_package, "Cell", lambda scenario, gui: real_cell(scenario))  # no window here
    shown: list[list[AgentView]] = []
    canvases: list[Recorder] = []

    class RecordingViewer(Viewer):
        def __init__(self, canvas, layout):
            assert canvas.names()  # the cell's simulator, with the bodies
            canvases.append(Recorder())
            super().__init__(canvases[-1], layout)

        def show(self, views):
            shown.append(list(views))
            return super().show(views)

    paced: list[float] = []

    class RecordingPacer(Pacer):
        def pace(self, simulated_t):
            paced.append(simulated_t)
            return super().pace(simulated_t)

    monkeypatch.setattr(viewer_module, "Viewer", RecordingViewer)
    monkeypatch.setattr(pacer_module, "Pacer", RecordingPacer)
    seen: set[tuple[str, str]] = set()

    class CheckedWatch(watch_module.Watch):
        def show(self, t, floor, humans):
            super().show(t, floor, humans)
            views, obs = shown[-1], floor.obs
            assert [v.id for v in views] == [a.id for a in floor.agents]
            for a, v in zip(floor.agents, views, strict=True):
                assert v.kind == a.kind.value and v.task_id == a.current and v.queued == len(a.queue)
                assert v.task_type == (floor.workflow.tasks[a.current].type if a.current is not None else None)
                if v.kind == "human":
                    status = obs.humans[a.slot]
                    assert v.position == status.position and v.station == status.station
                    assert v.fatigue == humans[a.index].fatigue
                    assert v.colour == COLOURS[episode.semaphore.colour(v.fatigue)]
                    assert (v.activity == "travelling") == status.walking
                else:
                    assert v.position == tuple(floor.cell.layout.robot_bases[a.slot]) and v.fatigue is None
                    assert (v.activity == "travelling") == floor.cell.robot_states[a.slot].travelling
                if v.activity == "working":
                    assert a.current is not None
                seen.add((v.kind, v.activity))

    monkeypatch.setattr(watch_module, "Watch", CheckedWatch)
    episode = Episode(
        load_scenario(),
        EpisodeOptions(method="paper", seed=3, cycles=CYCLES, oracle="off", gui=True, gui_speed=math.inf),
    )
    episode.run()
    assert len(shown) == CYCLES
    assert paced == [(k + 1) * episode.h for k in range(CYCLES)]
    assert {
        ("human", "working"),
        ("human", "travelling"),
        ("robot", "travelling"),
        ("robot", "working"),
        ("robot", "idle"),
    } <= seen
    (canvas,) = canvases
    assert canvas.calls[0] == ("panels", False) and canvas.calls[1][0] == "camera"
    agent_texts = [c for c in canvas.texts() if c[1].startswith(("human0", "robot0", "fatigue"))]
    assert 3 <= len(agent_texts) < 3 * CYCLES / 2  # drawn on change, not every cycle


def test_without_gui_nothing_of_the_viewer_runs(monkeypatch):
    from fatigue_auction.twin import watch as watch_module

    monkeypatch.delitem(sys.modules, "fatigue_auction.twin.cell.viewer")
    monkeypatch.delitem(sys.modules, "fatigue_auction.twin.pacer")
    monkeypatch.setattr(watch_module, "Watch", lambda *args: pytest.fail("a watch opened without gui"))
    Episode(load_scenario(), EpisodeOptions(seed=1, cycles=20, oracle="off")).run()
    assert "fatigue_auction.twin.cell.viewer" not in sys.modules
    assert "fatigue_auction.twin.pacer" not in sys.modules
