"""The shift cell's layouts: in the shared one both robots serve stations, each robot's IK reaching exactly the
robot stations the scenario says (its tool then at the station, by forward kinematics), in the balance of work
computed by hand from the task table; the first layout stays a named variant, robot 1 at fasten only."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.twin.balance import robot_balance
from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.robot import Robot
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.sim import Simulator

SHARED = load_scenario("shift")
FASTEN_ONLY = load_scenario("shift_fasten_only")
HANDOVERS_0 = {"handover_tray_loading", "handover_part_transfer"}
HANDOVERS_1 = {"handover_quality_inspection", "handover_packaging"}


@pytest.fixture(scope="module")
def balances():
    return {"shared": robot_balance(SHARED), "fasten_only": robot_balance(FASTEN_ONLY)}


def test_each_robot_reaches_the_stations_the_layout_says(balances):
    b = balances["shared"]
    assert b.reaches[0] == {"tray_loading", "place"} | HANDOVERS_0
    assert b.reaches[1] == {"part_transfer", "pick", "fasten"} | HANDOVERS_1
    assert not b.shared and not b.unreached
    old = balances["fasten_only"]
    assert old.reaches[0] == {"tray_loading", "part_transfer", "pick", "place"} | HANDOVERS_0
    assert old.reaches[1] == {"fasten"} | HANDOVERS_1


def test_the_tool_is_at_each_reached_station_by_forward_kinematics():
    """Two paths: the IK's joint angles, posed in the simulator, put tool0 within 0.1 mm of the station's point."""
    layout = CellLayout.from_scenario(SHARED)
    sim = Simulator(gui=False)
    home = np.radians(layout.robot_home_deg)
    robots = [Robot(sim, base, 0.5, 200.0, f"r{i}") for i, base in enumerate(layout.robot_bases[:2])]
    for robot, stations in zip(robots, (("tray_loading", "place"), ("part_transfer", "pick", "fasten")), strict=True):
        for name in stations:
            tool = layout.robot_stations[name].tool
            q = robot.ik(tool, home).q
            assert np.linalg.norm(np.subtract(robot.tool_position(q), tool)) < 1e-4, name
    sim.close()


def test_the_balance_of_work_is_the_task_tables(balances):
    # robot_s / mean_interarrival_s per station, by hand: tray_loading 60/60, place 40/45; part_transfer 35/70,
    # pick 32.5/45, fasten 45/80.
    assert balances["shared"].load == pytest.approx((1 + 8 / 9, 1 / 2 + 13 / 18 + 9 / 16), abs=1e-12)
    assert balances["shared"].load == pytest.approx((1.888889, 1.784722), abs=1e-6)
    # The first layout: robot 0 all but fasten, robot 1 fasten.
    assert balances["fasten_only"].load == pytest.approx((1 + 1 / 2 + 13 / 18 + 8 / 9, 9 / 16), abs=1e-12)
    # At 1.5x demand every load scales by 1.5.
    high = robot_balance(SHARED.with_overrides({"workflow.demand": 1.5}))
    assert high.load == pytest.approx(tuple(1.5 * x for x in balances["shared"].load), rel=1e-12)


def test_a_station_two_robots_reach_is_shared_work():
    # place moved between the two bases (0.85 m from each): both arms reach it, so the allocation splits its work.
    b = robot_balance(SHARED.with_overrides({"cell.robot_stations.place.tool": [0.6, -0.6, 0.92]}))
    assert b.shared == pytest.approx({"place": 40 / 45})
    assert b.load == pytest.approx((1.0, 1 / 2 + 13 / 18 + 9 / 16))


def test_the_variant_is_the_shift_scenario_but_for_its_poses():
    old, new = FASTEN_ONLY.data, SHARED.data
    assert {k: v for k, v in old.items() if k != "cell"} == {k: v for k, v in new.items() if k != "cell"}
    changed = {
        k for k in new["cell"]["robot_stations"] if old["cell"]["robot_stations"][k] != new["cell"]["robot_stations"][k]
    }
    assert changed == {"pick", "part_transfer"}


def test_extends_names_a_scenario(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "no_such_cell"\n')
    with pytest.raises(ScenarioError, match="extends: no bundled scenario 'no_such_cell'"):
        load_scenario(bad)
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match="in a cycle"):
        load_scenario(a)
    child = tmp_path / "child.toml"
    child.write_text('extends = "shift"\n[workflow]\ndemand = 1.5\n')
    s = load_scenario(child)
    assert s.data["workflow"]["demand"] == 1.5 and s.data["agents"]["robots"] == 2
