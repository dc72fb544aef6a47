"""The human avatar: its structure, analytic reaching, walking paths and the speed bounds safety uses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fatigue_auction.twin.human_body import BODY, JOINTS, HumanAvatar, WalkPath
from fatigue_auction.twin.layout import ROLES, CellLayout, HumanStation, path_length
from fatigue_auction.twin.sim import Simulator


@pytest.fixture(scope="module")
def layout():
    return CellLayout.from_scenario()


@pytest.fixture(scope="module")
def avatar(layout):
    sim = Simulator()
    yield HumanAvatar(sim, layout.human_body)
    sim.close()


def test_22_revolute_joints_and_13_primitives(avatar):
    joints = avatar.sim.joints(BODY)
    assert len(joints) == 22 == len(JOINTS) and all(j.revolute for j in joints)
    assert len(avatar.collision_links) == 13
    shapes = [avatar.sim.collision_primitives(BODY, link)[0][0] for link in avatar.collision_links]
    assert shapes.count("capsule") == 10 and shapes.count("sphere") == 1 and shapes.count("box") == 2


def test_segment_lengths_are_50th_percentile(avatar, layout):
    """Shoulder-to-elbow and elbow-to-palm distances in PyBullet's pose are the configured lengths."""
    st = layout.station("part_transfer")
    avatar.apply(avatar.reaching(st))
    links = {name: i for i, name in avatar.link_names.items()}
    shoulder = np.asarray(avatar.sim.link_pose(BODY, links["r_upper_arm"])[0])
    elbow = np.asarray(avatar.sim.link_pose(BODY, links["r_forearm"])[0])
    assert np.linalg.norm(elbow - shoulder) == pytest.approx(0.279, abs=1e-6)
    palm = np.asarray(avatar.hand_position())
    assert np.linalg.norm(palm - elbow) == pytest.approx(0.257 + 0.08 / 2, abs=1e-6)


@pytest.mark.parametrize("role", ROLES)
def test_analytic_reach_puts_the_palm_on_the_work_point(avatar, layout, role):
    st = layout.station(role)
    avatar.apply(avatar.reaching(st))
    assert avatar.hand_position() == pytest.approx(st.reach, abs=1e-3)  # PyBullet FK cross-check


def test_shoulder_position_matches_pybullet(avatar, layout):
    st = layout.station("tray_loading")
    posture = avatar.reaching(st)
    avatar.apply(posture)
    links = {name: i for i, name in avatar.link_names.items()}
    lean = posture.joints[JOINTS.index("waist_flex")]
    assert avatar.sim.link_pose(BODY, links["r_upper_arm"])[0] == pytest.approx(
        tuple(avatar.shoulder_position(st.stand, st.facing, lean)), abs=1e-6
    )


def test_unreachable_work_point_is_reported(avatar):
    far = HumanStation(stand=(0.0, 0.0), approach=(0.0, 0.0), reach=(2.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="cannot reach"):
        avatar.reaching(far)


def test_standing_feet_rest_on_the_floor(avatar, layout):
    avatar.apply(avatar.standing((0.0, 3.0), 0.0))
    lows = [
        avatar.sim.aabbs(BODY, [link])[0][0][2] for link in avatar.collision_links if avatar.segments[link] == "foot"
    ]
    assert lows == pytest.approx([0.0, 0.0], abs=0.005)


def test_walking_path_goes_through_the_aisle(layout):
    path = layout.walking_path(layout.station("packaging").stand, "hmi_supervision", "packaging")
    assert path == [(1.75, 1.15), (1.75, 1.5), (-1.6, 1.5), (-1.6, 1.62)]
    assert path_length(path) == pytest.approx(0.35 + 3.35 + 0.12)
    walk = WalkPath(path)
    assert walk.at(0.35) == ((1.75, 1.5), pytest.approx(math.pi / 2))
    xy, yaw = walk.at(0.35 + 1.0)
    assert xy == pytest.approx((0.75, 1.5)) and yaw == pytest.approx(math.pi)
    assert walk.at(99.0)[0] == pytest.approx((-1.6, 1.62))


def test_human_state_work_timers_look_ahead_and_step_uses_them(layout):
    from fatigue_auction.twin.human_body import HumanState

    hu = HumanState("packaging", layout.station("packaging"))
    hu.busy, hu.dwell_left = True, 0.25
    assert hu.work_timers(0.1, 2) == (pytest.approx(0.2), pytest.approx(0.05), False)
    assert hu.work_timers(0.1, 5) == (pytest.approx(0.25), 0.0, True)
    assert (hu.worked, hu.dwell_left, hu.busy) == (0.0, 0.25, True)  # looking ahead changes nothing
    # Idle at its station (no path), stepping works the dwell sub-step by sub-step with the same arithmetic.
    done = [hu.step(0.1, 1.3, layout.stations) for _ in range(4)]
    assert done == [False, False, True, False] and not hu.busy
    assert hu.worked == pytest.approx(0.25) and hu.dwell_left == 0.0
