"""Speed and separation monitoring and the distance monitor: worked numbers, exact gaps, contact edge."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fatigue_auction.twin.distance import CULL_M, DistanceMonitor
from fatigue_auction.twin.geometry import segment_distance
from fatigue_auction.twin.safety import (
    SafetyParams,
    classify,
    protective_distance,
    ramp,
    slowdown_distance,
    speed_scale,
    stop_distance,
)
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.sim import LinkSpec, Shape, Simulator


@pytest.fixture(scope="module")
def params():
    return SafetyParams.from_scenario()


def test_protective_distance_matches_the_worked_examples(params):
    # v_r 1.0 m/s, T_r 0.1 s, T_s 0.3 s, B 0.15 m, C 0, Z_d 0.1 m -> 0.99 m; throttled to 0.25 m/s -> 0.63 m.
    assert protective_distance(1.0, params) == pytest.approx(0.99)
    assert protective_distance(0.25, params) == pytest.approx(0.63)
    # Both exceed the fixed 0.5 m zone of the study, which holds only for T_r + T_s below ~0.28 s.
    assert stop_distance(1.0, params) == pytest.approx(0.99)


def test_close_approach_speed_applies_inside_half_a_metre():
    p = (
        load_scenario()
        .with_overrides(
            {
                "safety.stop_times_s": [0.0, 0.0, 0.0],
                "safety.stop_distances_m": [0.0, 0.0, 0.0],
                "safety.human_uncertainty_m": 0.0,
            }
        )
        .section("safety", SafetyParams)
    )
    # 2.0 m/s * 0.1 s + 0.5 m/s * 0.1 s = 0.25 m <= 0.5 m: the ISO 13855 close-approach speed is kept.
    assert protective_distance(0.5, p) == pytest.approx(2.0 * 0.1 + 0.5 * 0.1)


def test_stop_data_extends_beyond_the_table(params):
    # Past 1.0 m/s the last segment continues: T_s rises 0.1 s and B 0.125 m per 0.75 m/s.
    v = 1.75
    t_s, b = 0.3 + 0.1, 0.15 + 0.125
    assert protective_distance(v, params) == pytest.approx(1.6 * (0.1 + t_s) + v * 0.1 + b + 0.1)


def test_speed_scale_limits(params):
    stop = stop_distance(2.0, params)
    slow = slowdown_distance(stop, "green", params)
    assert speed_scale(slow + 0.01, 2.0, "green", params) == 1.0
    assert speed_scale(stop_distance(0.0, params) - 0.01, 2.0, "green", params) == 0.0


@settings(max_examples=200, deadline=None)
@given(d=st.floats(0.0, 3.0), v=st.floats(0.0, 3.0), colour=st.sampled_from(["green", "orange", "red"]))
def test_speed_scale_is_the_fixed_point_of_the_ramp(d, v, colour):
    p = SafetyParams.from_scenario()
    s = speed_scale(d, v, colour, p)
    stop = stop_distance(s * v, p)
    assert 0.0 <= s <= 1.0
    assert s == pytest.approx(ramp(d, stop, slowdown_distance(stop, colour, p)), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(d=st.floats(0.0, 3.0), v=st.floats(0.0, 3.0))
def test_a_tired_human_never_lets_the_robot_go_faster(d, v):
    p = SafetyParams.from_scenario()
    g, o, r = (speed_scale(d, v, c, p) for c in ("green", "orange", "red"))
    assert g >= o >= r


def test_semaphore_widens_the_slow_down_band(params):
    assert slowdown_distance(0.5, "orange", params) == pytest.approx(0.5 + 0.5 + 0.3)
    assert slowdown_distance(0.5, "red", params) == pytest.approx(0.5 + 0.5 + 0.6)
    with pytest.raises(ValueError, match="semaphore"):
        slowdown_distance(0.5, "blue", params)


def test_classification_order():
    assert classify(True, -0.01, 0.5, True, True) == "collision"
    assert classify(False, 0.3, 0.5, True, True) == "separation_violation"
    assert classify(False, 0.3, 0.5, False, True) == "throttled"  # inside S_p but the arm is still
    assert classify(False, 0.9, 0.5, True, False) == "safe"


def test_bad_safety_values_are_named():
    with pytest.raises(ScenarioError, match=r"safety\.stop_speeds: must start at 0"):
        load_scenario().with_overrides({"safety.stop_speeds": [0.1, 0.25, 1.0]}).section("safety", SafetyParams)
    with pytest.raises(ScenarioError, match=r"safety\.substeps"):
        load_scenario().with_overrides({"safety.substeps": 0}).section("safety", SafetyParams)


# -- exact distances between primitives ----------------------------------------------------------------

CAPSULE_RADIUS, CAPSULE_LENGTH, SPHERE_RADIUS = 0.05, 0.4, 0.03


@pytest.fixture()
def pair():
    """A capsule along z (one link on a fixed base) and a free sphere body, and their monitor."""
    sim = Simulator()
    tiny = Shape("sphere", radius=1e-3)
    sim.add_multibody(
        "a",
        tiny,
        0.0,
        [
            LinkSpec(
                "cap", -1, (0, 0, 0), (0, 0, 1), Shape("capsule", radius=CAPSULE_RADIUS, length=CAPSULE_LENGTH), 1.0
            )
        ],
        (1, 1, 1, 1),
    )
    sim.add_multibody("b", Shape("sphere", radius=SPHERE_RADIUS), 0.0, [], (1, 0, 0, 1))
    sim.set_base_pose("a", (0.0, 0.0, 1.0), (0, 0, 0, 1))
    sim.set_joints("a", [0], [[0.0]])
    yield sim, DistanceMonitor(sim, "a", [0], "b", [-1])
    sim.close()


@pytest.mark.parametrize("gap", [0.050, 0.010, 0.002])
def test_sphere_gap_to_a_capsule_reads_back_exactly(pair, gap):
    sim, monitor = pair
    # Beside the capsule's cylinder, and beyond its spherical end cap.
    for position in [
        (CAPSULE_RADIUS + SPHERE_RADIUS + gap, 0.0, 1.1),
        (0.0, 0.0, 1.0 + CAPSULE_LENGTH / 2 + CAPSULE_RADIUS + SPHERE_RADIUS + gap),
    ]:
        sim.set_base_pose("b", position, (0, 0, 0, 1))
        prox = monitor.measure()
        assert prox.distance == pytest.approx(gap, abs=1e-6)
        assert not prox.contact
        bound = monitor.bounds(monitor.current_pose("a"), monitor.current_pose("b"))[0]
        assert bound[0, 0] == pytest.approx(gap, abs=1e-9)  # the capsule bound is exact too


def test_exact_touching_is_contact(pair):
    sim, monitor = pair
    sim.set_base_pose("b", (CAPSULE_RADIUS + SPHERE_RADIUS, 0.0, 1.0), (0, 0, 0, 1))
    prox = monitor.measure()
    assert abs(prox.distance) < 1e-6 and prox.contact
    # PyBullet's own query with a zero radius may return nothing at exactly touching: the monitor never
    # relies on that; its query radius is always positive.
    sim.set_base_pose("b", (CAPSULE_RADIUS + SPHERE_RADIUS - 0.01, 0.0, 1.0), (0, 0, 0, 1))
    prox = monitor.measure()
    assert prox.distance == pytest.approx(-0.01, abs=1e-6) and prox.contact


# -- the segment-distance kernel against brute force ---------------------------------------------------

coord = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coord, coord, coord)


@settings(max_examples=200, deadline=None)
@given(p0=point, p1=point, q0=point, q1=point, degenerate=st.sampled_from(["none", "p", "q", "both"]))
# Nearly antiparallel segments touching end to end (found by hypothesis: the parallel case once took the wrong end).
@example(
    p0=(0.0, 0.0, 0.0), p1=(1.0, 0.0, 0.0), q0=(1.0, 0.0, 0.0), q1=(0.0, 0.0, 1.1920928955078125e-07), degenerate="none"
)
def test_segment_distance_matches_dense_sampling(p0, p1, q0, q1, degenerate):
    p0, p1, q0, q1 = map(np.array, (p0, p1, q0, q1))
    if degenerate in ("p", "both"):
        p1 = p0.copy()
    if degenerate in ("q", "both"):
        q1 = q0.copy()
    d = segment_distance(p0, p1, q0, q1)
    u = np.linspace(0, 1, 201)
    a = p0 + np.outer(u, p1 - p0)
    b = q0 + np.outer(u, q1 - q0)
    sampled = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
    step = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 200
    assert d <= sampled + 1e-9
    assert d >= sampled - step - 1e-9
    assert d >= 0 and math.isfinite(d)


# -- the monitor in the cell: own kinematics against PyBullet, bounds against exact distances ----------


@pytest.mark.parametrize("body", ["robot", "human"])
def test_forward_kinematics_matches_pybullet(cell, body):
    from fatigue_auction.twin.geometry import forward_kinematics

    tree = cell.sim.kinematic_tree(body)
    n = len(tree.parent)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, n) * (np.linalg.norm(tree.axis, axis=1) > 0)
        cell.sim.set_joints(body, list(range(n)), [[v] for v in q])
        if body == "human":
            cell.sim.set_base_pose(body, tuple(rng.uniform(-1, 1, 3)), (0.0, 0.0, 0.6, 0.8))
        position, orientation = cell.sim.base_pose(body)
        pos, rot, _ = forward_kinematics(
            np.array(position),
            np.array(orientation),
            q,
            tree.parent,
            tree.joint_pos,
            tree.joint_rot,
            tree.axis,
            tree.inertial_pos,
            tree.inertial_rot,
        )
        for j in range(n):
            assert pos[j] == pytest.approx(cell.sim.link_com(body, j), abs=1e-9)
            assert rot[j] == pytest.approx(cell.sim.inertial_rotation(body, j), abs=1e-9)
    cell.reset(0)


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-0.6, 1.2),
    y=st.floats(0.3, 1.4),
    yaw=st.floats(-3.1, 3.1),
    q=st.lists(st.floats(-1.2, 1.2), min_size=6, max_size=6),
    phase=st.floats(0, 3),
)
def test_monitor_bounds_and_minimum_against_every_pair(cell, x, y, yaw, q, phase):
    """Bounds never exceed the exact pair distances; the monitor's answer is the brute-force minimum."""
    mon, robot, avatar = cell.separation.monitor(0, 0), cell.robots[0], cell.avatars[0]
    robot.set_configuration(np.array(q))
    avatar.apply(avatar.walking((x, y), yaw, phase))
    bound, lowest = mon.bounds(mon.current_pose("robot"), mon.current_pose("human"))
    assert bound.shape == (1, len(robot.collision_links) * len(avatar.collision_links))  # one instant
    bound = bound[0]
    assert lowest[0] == bound.min()
    pairs = [(i, j) for i in robot.collision_links for j in avatar.collision_links]
    exact = np.array([cell.sim.closest("robot", i, "human", j, 100.0)[0] for i, j in pairs])
    assert np.all(bound <= exact + 1e-7)
    robot_box = [robot.link_names[i] in ("base_link", "link_1") for i, _ in pairs]
    human_box = [avatar.segments[j] == "foot" for _, j in pairs]
    near = bound < lowest[0] + CULL_M  # the pairs whose bound is computed, not culled
    capsules = near & ~np.array(robot_box) & ~np.array(human_box)
    assert bound[capsules] == pytest.approx(exact[capsules], abs=1e-6)  # exact for capsules
    # Box against capsule, apart: the exact distance to the sharp box; PyBullet rounds the box's edges (< 1 mm).
    box_capsule = near & (np.array(robot_box) != np.array(human_box)) & (exact > 1e-3)
    assert np.all(exact[box_capsule] - bound[box_capsule] < 1e-3)
    prox = mon.exact(bound)
    assert prox.distance == pytest.approx(exact.min(), abs=1e-9)
    cell.scene.forget()
