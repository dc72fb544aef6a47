"""The cell's power-and-force-limiting mode: contact between a robot and the partner it is in PFL with is
intended at or below the cap, any other contact is a collision, the partner is left out of the robot's speed
and separation monitoring, and the cap slows the robot's travel. The study's part-transfer pose puts the
robot's tool 5 cm from the operator's work point: an operator working there is in contact with the arm."""

from __future__ import annotations

import math

import pytest

from fatigue_auction.twin.cell import Cell, HumanCommand, PflPair, RobotCommand

H = 0.1


@pytest.fixture(scope="module")
def cell(two_by_two):
    with Cell(two_by_two) as c:
        yield c


def in_contact(cell: Cell, pfl: dict[int, PflPair] | None):
    """Robot 0 at part transfer, human 0 working there (in contact with it); the observations once both are."""
    cell.reset(0)
    cell.advance(H, robots={0: RobotCommand("part_transfer", 60.0)})
    for _ in range(50):  # the arm at its pose (then dwelling: monitoring does not move it)
        cell.advance(H)
    assert cell.robot_places(0) == ("part_transfer",)
    obs = cell.advance(H, humans={0: HumanCommand("part_transfer", 60.0)}, pfl=pfl)
    out = []
    for _ in range(100):
        obs = cell.advance(H, pfl=pfl)
        out.append(obs)
    return out


def test_the_partners_contact_is_intended_and_another_humans_a_collision(cell):
    v_max = 1.19
    alone = in_contact(cell, None)
    assert alone[-1].min_distance < 0  # the contact by design of the study's part-transfer pose
    assert alone[-1].cycle_class == "collision" and alone[-1].robots[0].cycle_class == "collision"
    assert alone[-1].ssm_distance == alone[-1].min_distance and math.isinf(alone[-1].pfl_distance)
    partner = in_contact(cell, {0: PflPair(0, v_max)})
    last = partner[-1]
    assert last.cycle_class == "intended_contact"
    assert last.pfl_distance == last.min_distance < 0 and last.pfl_speed == 0.0 and last.pfl_v_max == v_max
    assert last.ssm_distance > 0  # human 1, at packaging, is monitored as before
    # The same contact while robot 0 is in PFL with human 1 (elsewhere): human 0 is not its partner.
    other = in_contact(cell, {0: PflPair(1, v_max)})
    assert other[-1].cycle_class == "collision"
    assert other[-1].ssm_distance < 0 < other[-1].pfl_distance


def test_the_cap_slows_travel_and_the_partner_does_not(cell):
    """Robot 0 travels home from part transfer with human 0 working there, close: under SSM the human holds
    it still; in PFL with it, the robot moves at the cap."""
    for pfl, moves in ((None, False), ({0: PflPair(0, 0.05)}, True)):
        cell.reset(0)
        cell.advance(H, robots={0: RobotCommand("part_transfer", 0.0)})
        for _ in range(50):
            cell.advance(H)
        cell.advance(H, humans={0: HumanCommand("part_transfer", 60.0)})
        for _ in range(100):
            cell.advance(H)
        obs = cell.advance(H, robots={0: RobotCommand("home", 0.0)}, pfl=pfl)
        for _ in range(3):
            obs = cell.advance(H, pfl=pfl)
        r = obs.robots[0]
        assert r.moving is moves
        if moves:
            assert r.speed == pytest.approx(0.05) and r.speed <= r.pfl_v_max
            assert r.speed_scale < 1.0
        else:
            assert r.speed_scale == 0.0


def test_a_pfl_pair_is_checked(cell):
    cell.reset(0)
    with pytest.raises(IndexError, match="human index 2"):
        cell.advance(H, pfl={0: PflPair(2, 1.0)})
    with pytest.raises(ValueError, match="cap must be >= 0"):
        cell.advance(H, pfl={0: PflPair(0, -1.0)})


def test_joint_work_needs_a_hand_over_point_clear_of_the_operator_and_near_its_work():
    from fatigue_auction.twin.scenario import ScenarioError, load_scenario
    from fatigue_auction.twin.scenario_check import check_scenario

    shift = load_scenario("shift")
    check_scenario(shift)
    # A joint task at a station without a hand-over point.
    with pytest.raises(ScenarioError, match=r"workflow\.tasks\.station_4\.joint: joint work at 'material_delivery'"):
        check_scenario(shift.with_overrides({"workflow.tasks.station_4.joint": True}))
    # A hand-over point beyond handover_reach_m of the station's work point: no shared workspace.
    far = shift.with_overrides({"cell.handovers.part_transfer": "place"})
    with pytest.raises(ScenarioError, match=r"cell\.handovers\.part_transfer: 'place' is 0\.8\d\d m from"):
        check_scenario(far)
    # The study's part-transfer pose (its tool 5 cm from the work point; robot 0's in the cell's first layout)
    # puts the arm into the operator.
    inside = load_scenario("shift_fasten_only").with_overrides({"cell.handovers.part_transfer": "part_transfer"})
    check_scenario(inside)  # (plain data: the layout cannot tell; the cell measures it)
    with pytest.raises(ValueError, match=r"cell\.handovers\.part_transfer: robot 0 at 'part_transfer' comes within -"):
        Cell(inside)


def test_the_shift_cells_hand_over_points_are_clear_and_reach_the_lower_arm_and_hand():
    from fatigue_auction.twin.pfl import transient_speed_limit
    from fatigue_auction.twin.scenario import load_scenario

    with Cell(load_scenario("shift")) as shift:
        assert set(shift.handover_clearances) == {
            (0, "tray_loading"),
            (0, "part_transfer"),
            (1, "quality_inspection"),
            (1, "packaging"),
        }
        assert all(0.1 < gap < 0.2 for gap in shift.handover_clearances.values())
        for station in shift.layout.handovers:
            assert shift.reachable_regions(station) == ("hand", "lower_arm")
            assert shift.pfl_limit(station) == (transient_speed_limit("lower_arm", shift.pfl), "lower_arm")
        with pytest.raises(KeyError, match="no hand-over point for joint work at human station 'material_delivery'"):
            shift.pfl_limit("material_delivery")


def test_the_still_step_shortcut_reports_the_pfl_verdicts_of_the_long_way(cell, two_by_two):
    from fatigue_auction.twin.cell import FastPaths

    with Cell(two_by_two, fast_paths=FastPaths.none()) as long_way:
        for pfl in (None, {0: PflPair(0, 1.19)}, {0: PflPair(1, 1.19)}):
            fast, slow = in_contact(cell, pfl), in_contact(long_way, pfl)
            assert cell.still_steps_taken > 0
            for a, b in zip(fast, slow, strict=True):
                assert (a.cycle_class, a.min_distance, a.ssm_distance, a.pfl_distance, a.pfl_speed, a.pfl_v_max) == (
                    b.cycle_class,
                    b.min_distance,
                    b.ssm_distance,
                    b.pfl_distance,
                    b.pfl_speed,
                    b.pfl_v_max,
                )
                assert [r.cycle_class for r in a.robots] == [r.cycle_class for r in b.robots]
