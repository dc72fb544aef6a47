"""The LR Mate 200iD/7L model: published kinematics, inverse kinematics, timed motions and their energy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.robot import BODY, QUINTIC_PEAK, Robot
from fatigue_auction.twin.sim import Simulator

# The published table (FANUC's LR Mate 200iD/7L data sheet): limits (deg), max speed (deg/s), effort (N m).
TABLE = {
    "joint_1": (-170, 170, 370, 600),
    "joint_2": (-100, 145, 310, 600),
    "joint_3": (-70, 213, 410, 300),
    "joint_4": (-190, 190, 550, 70),
    "joint_5": (-125, 125, 545, 40),
    "joint_6": (-360, 360, 1000, 20),
}
MASSES = [5.41, 10.9, 2.07, 3.07, 0.428, 0.0129]


@pytest.fixture(scope="module")
def robot():
    sim = Simulator()
    yield Robot(sim, (0.0, 0.0, 0.0), speed_fraction=0.5, energy_sample_hz=400.0)
    sim.close()


def test_tool0_at_the_zero_pose(robot):
    assert robot.tool_position(np.zeros(6)) == pytest.approx((0.550, 0.0, 0.805), abs=1e-6)


def test_joint_limits_speeds_and_efforts_match_the_table(robot):
    assert robot.joint_names == list(TABLE)
    for i, (lo, hi, speed, effort) in enumerate(TABLE.values()):
        assert math.degrees(robot.lower[i]) == pytest.approx(lo)
        assert math.degrees(robot.upper[i]) == pytest.approx(hi)
        assert math.degrees(robot.max_velocity[i]) == pytest.approx(speed)
        assert robot.max_effort[i] == pytest.approx(effort)


def test_link_masses_match_the_vendor_description(robot):
    assert [robot.sim.link_mass(BODY, j) for j in robot.joint_indices] == pytest.approx(MASSES)
    # Frame-only links carry a tiny inertial, not PyBullet's 1 kg default.
    assert robot.sim.link_mass(BODY, robot.tool_link) < 1e-3


def test_reach_to_the_wrist_centre_is_911_mm(robot):
    wrist = robot.joint_indices[4]  # link_5's origin is the wrist centre (J5 axis meets J4 and J6)

    def reach(j2: float, j3: float) -> float:
        robot.set_configuration(np.array([0.0, j2, j3, 0.0, 0.0, 0.0]))
        p = robot.sim.link_pose(BODY, wrist)[0]
        return math.hypot(p[0], p[1])

    # Over the J2-J3 workspace (J1 turns the reach about its own axis, J4-J6 do not move the wrist centre):
    # a 2 degree grid, then a 0.05 degree grid around its best point.
    j2s = np.radians(np.arange(-100, 145.1, 2.0))
    j3s = np.radians(np.arange(-70, 213.1, 2.0))
    _, b2, b3 = max((reach(a, b), a, b) for a in j2s for b in j3s)
    fine = np.radians(np.arange(-2, 2.01, 0.05))
    best = max(
        reach(b2 + a, b3 + b)
        for a in fine
        for b in fine
        if robot.lower[1] <= b2 + a <= robot.upper[1] and robot.lower[2] <= b3 + b <= robot.upper[2]
    )
    assert best == pytest.approx(0.911, abs=0.002)


@pytest.mark.parametrize("station", ["pick", "place", "fasten"])
def test_ik_reaches_every_robot_station_pointing_down(robot, station):
    layout = CellLayout.from_scenario()
    home = np.radians(layout.robot_home_deg)
    # This fixture's base is at the origin: shift the station into its frame.
    base = np.asarray(layout.robot_bases[0])
    target = tuple(np.asarray(layout.robot_station(station).tool) - base)
    q = robot.solve_ik(target, home, station)
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    pos, orn = robot.sim.link_pose(BODY, robot.tool_link)
    assert pos == pytest.approx(target, abs=1e-4)
    z_axis = np.array(
        [
            2 * (orn[0] * orn[2] + orn[1] * orn[3]),
            2 * (orn[1] * orn[2] - orn[0] * orn[3]),
            1 - 2 * (orn[0] ** 2 + orn[1] ** 2),
        ]
    )
    assert z_axis == pytest.approx([0, 0, -1], abs=1e-3)


def test_unreachable_station_is_named(robot):
    with pytest.raises(ValueError, match=r"'far'.*out of reach"):
        robot.solve_ik((2.0, 0.0, 0.3), np.zeros(6), "far")


def test_motion_time_scales_to_half_the_joint_speed_limits(robot):
    q0 = np.zeros(6)
    q1 = np.radians([40.0, 20.0, -10.0, 90.0, 30.0, 0.0])
    m = robot.plan(q0, q1)
    expected = max(QUINTIC_PEAK * abs(d) / (0.5 * v) for d, v in zip(q1 - q0, robot.max_velocity, strict=True))
    assert m.duration_s == pytest.approx(expected)
    t = np.linspace(0, m.duration_s, 2001)
    q = np.array([m.position(x) for x in t])
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed.max(axis=0) <= 0.5 * robot.max_velocity * (1 + 1e-4))
    # The limiting joint reaches its half-speed limit at mid-motion.
    assert np.max(speed.max(axis=0) / (0.5 * robot.max_velocity)) == pytest.approx(1.0, abs=1e-3)
    assert m.position(0.0) == pytest.approx(q0) and m.position(m.duration_s) == pytest.approx(q1)


def test_energy_of_a_single_joint_move_matches_the_hand_computation(robot):
    """J1 alone turns the rest of the arm about the vertical axis: gravity does no work, the inertia about
    the axis is constant, so sum |tau qdot| integrates to I * v_peak^2 (kinetic energy gained, then
    braked away), with v_peak = 1.875 * dq / T of the quintic blend."""
    q0 = np.radians([0.0, 30.0, -20.0, 0.0, -60.0, 0.0])
    q1 = q0 + np.radians([90.0, 0, 0, 0, 0, 0])
    m = robot.plan(q0, q1)
    robot.set_configuration(q0)
    inertia = 0.0
    for link in robot.joint_indices:  # parallel-axis theorem about the world z axis through J1
        mass = robot.sim.link_mass(BODY, link)
        com = np.asarray(robot.sim.link_com(BODY, link))
        local = np.asarray(robot.sim.local_inertia(BODY, link))
        rot = robot.sim.inertial_rotation(BODY, link)
        inertia += (rot @ np.diag(local) @ rot.T)[2, 2] + mass * (com[0] ** 2 + com[1] ** 2)
    v_peak = QUINTIC_PEAK * math.radians(90.0) / m.duration_s
    assert m.energy_j == pytest.approx(inertia * v_peak**2, rel=2e-3)


def test_peak_speed_is_the_fastest_sampled_point(robot):
    m = robot.plan(np.zeros(6), np.radians([90.0, 0, 0, 0, 0, 0]))
    # J1 at its half-speed peak swings tool0 (0.55 m from the axis) at 0.55 * omega.
    omega = QUINTIC_PEAK * math.radians(90.0) / m.duration_s
    assert m.peak_speed == pytest.approx(0.55 * omega, rel=0.01)


def test_a_move_is_planned_once_per_process_and_kept_read_only(robot):
    q0, q1 = np.zeros(robot.dof), np.full(robot.dof, 0.2)
    kept = robot.plan(q0, q1)
    assert robot.plan(q0.copy(), q1.copy()) is kept  # equal joint vectors, another array: the same move
    fresh = robot._plan(q0, q1)  # the planner itself, past the cache
    assert (kept.duration_s, kept.energy_j, kept.peak_speed) == (fresh.duration_s, fresh.energy_j, fresh.peak_speed)
    np.testing.assert_array_equal(kept.sample_energy, fresh.sample_energy)
    with pytest.raises(ValueError):
        kept.q1[0] = 1.0  # a shared move cannot be changed by one of its users
    # Another arm (here: another speed fraction) plans its own move.
    other = Robot(robot.sim, (0.0, 1.0, 0.0), robot.speed_fraction / 2, robot.energy_sample_hz, name="slow")
    assert other.plan(q0, q1).duration_s == pytest.approx(2 * kept.duration_s)


def test_robot_state_dwell_timer_known_answers():
    from fatigue_auction.twin.robot import RobotState

    r = RobotState(np.zeros(6))
    r.busy, r.dwell_left = True, 0.25
    assert not r.dwell(0.1, 2) and r.busy and r.dwell_left == pytest.approx(0.05)
    assert r.dwell(0.1, 5) and not r.busy and r.dwell_left == 0.0  # ends in the first of the 5 sub-steps
    # A dwell of zero ends at once; so does one within 1e-12 s of the sub-step.
    r.busy, r.dwell_left = True, 0.0
    assert r.dwell(0.1, 1) and not r.busy
    r.busy, r.dwell_left = True, 0.1 + 1e-13
    assert r.dwell(0.1, 1)
