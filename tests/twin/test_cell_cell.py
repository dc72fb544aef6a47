"""The composed cell as the co-simulation master sees it: plans, commands, observations, determinism."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from itertools import pairwise

import numpy as np
import pytest

from fatigue_auction.twin.cell import Cell, CellObservation, HumanCommand, RobotCommand
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

H = 0.1


def run_until(cell: Cell, done, limit: int = 400, **first) -> list[CellObservation]:
    out = [cell.advance(H, **first)]
    while not done(out[-1]) and len(out) < limit:
        out.append(cell.advance(H))
    return out


def test_plan_robot_task_is_travel_plus_dwell_and_cached(cell):
    cell.reset(0)
    plan = cell.plan_robot_task("pick", 2.0, robot=0)
    assert plan.start == "home"
    assert plan.duration_s == pytest.approx(plan.travel_s + 2.0)
    standby = cell.layout.standby_power_w
    assert plan.energy_j == pytest.approx(plan.travel_energy_j + standby * plan.duration_s)
    assert 0.3 < plan.travel_s < 2.0 and plan.travel_energy_j > 0
    again = cell.plan_robot_task("pick", 5.0, start="home", robot=0)
    assert again.travel_s == plan.travel_s and again.travel_energy_j == plan.travel_energy_j
    assert cell.motion("home", "pick", robot=0).duration_s == plan.travel_s  # one cached motion per pair
    # The way back is the same motion run backwards: inverse dynamics gives the same torques (M qdd, the
    # velocity-quadratic terms and gravity do not change sign), qdot flips, so sum |tau qdot| is equal.
    back = cell.plan_robot_task("home", 0.0, start="pick", robot=0)
    assert back.travel_s == pytest.approx(plan.travel_s)
    assert back.travel_energy_j == pytest.approx(plan.travel_energy_j, rel=1e-9)
    other = cell.plan_robot_task("fasten", 0.0, start="home", robot=0)
    assert other.travel_energy_j != pytest.approx(plan.travel_energy_j, rel=1e-3)


def test_unknown_names_and_bad_arguments_are_reported(cell):
    with pytest.raises(KeyError, match="unknown robot station 'weld'"):
        cell.plan_robot_task("weld", 1.0, robot=0)
    with pytest.raises(KeyError, match="unknown human station 'lunch'"):
        cell.plan_human_path("lunch", human=0)
    with pytest.raises(ValueError, match="dwell_s"):
        cell.plan_robot_task("pick", -1.0, robot=0)
    with pytest.raises(ValueError, match="semaphore"):
        cell.advance(H, semaphores=["blue"])
    with pytest.raises(ValueError, match="step h"):
        cell.advance(0.0)


@pytest.fixture(scope="module")
def unmonitored():
    with Cell(load_scenario().with_overrides({"safety.monitoring": False})) as c:
        yield c


def test_unhindered_robot_task_takes_its_planned_time_and_energy(unmonitored):
    # Even at material delivery the human is within the slow-down distance of a 1.9 m/s arm (S_p
    # ~1.5 m), so the planned time is only met with monitoring off.
    cell = unmonitored
    cell.reset(0)
    plan = cell.plan_robot_task("place", 1.0, robot=0)
    obs = run_until(cell, lambda o: o.robots[0].done, robots={0: RobotCommand("place", 1.0)})
    assert [o.robots[0].done for o in obs].count(True) == 1
    assert len(obs) == math.ceil(plan.duration_s / H - 1e-9)
    assert all(o.robots[0].speed_scale == 1.0 and o.robots[0].active for o in obs)
    assert obs[-1].robots[0].tool == pytest.approx(cell.layout.robot_station("place").tool, abs=1e-4)
    standby = cell.layout.standby_power_w
    assert sum(o.robot_energy_j for o in obs) == pytest.approx(plan.travel_energy_j + standby * H * len(obs))
    idle = cell.advance(H)
    assert not idle.robots[0].active and idle.robot_energy_j == pytest.approx(standby * H)


def test_throttling_costs_real_time(cell):
    cell.reset(0)
    # The human reaches into the shared zone at part transfer, next to the robot's pick point.
    run_until(
        cell,
        lambda o: o.humans[0].working and cell.human_states[0].worked > 0.6,
        humans={0: HumanCommand("part_transfer", 30.0)},
    )
    plan = cell.plan_robot_task("pick", 0.0, robot=0)
    obs = run_until(cell, lambda o: o.robots[0].done, limit=200, robots={0: RobotCommand("pick", 0.0)})
    assert all(o.cycle_class != "collision" for o in obs)
    assert any(o.robots[0].speed_scale < 1.0 for o in obs)
    assert any(o.cycle_class == "throttled" for o in obs)
    assert len(obs) > math.ceil(plan.duration_s / H) + 2  # slower than planned, or not done at all


def test_human_walks_then_works(cell):
    cell.reset(0)
    walk = cell.plan_human_path("packaging", human=0)
    start = cell.layout.station("material_delivery")
    path = cell.layout.walking_path(start.stand, "packaging", "material_delivery")
    assert walk == pytest.approx(sum(math.dist(a, b) for a, b in pairwise(path)) / 1.3)
    obs = run_until(cell, lambda o: o.humans[0].done, humans={0: HumanCommand("packaging", 2.0)})
    assert len(obs) == math.ceil((walk + 2.0) / H - 1e-9)
    walking = [o.humans[0].walking for o in obs]
    assert walking[0] and not walking[-1]
    assert walking.count(True) == pytest.approx(walk / H, abs=1)
    assert obs[-1].humans[0].position[:2] == pytest.approx(cell.layout.station("packaging").stand)


def test_same_commands_give_identical_observations():
    def episode() -> list[CellObservation]:
        with Cell() as c:
            c.reset(7)
            out = []
            script = {
                0: (RobotCommand("pick", 0.5), HumanCommand("part_transfer", 1.5)),
                25: (RobotCommand("fasten", 1.0), HumanCommand("quality_inspection", 1.0)),
                50: (RobotCommand("place", 0.3), None),
            }
            for k in range(80):
                robot, human = script.get(k, (None, None))
                out.append(
                    c.advance(H, robots={0: robot}, humans={0: human}, semaphores=["orange" if k > 40 else "green"])
                )
            return out

    assert episode() == episode()


def assert_plain(record) -> None:
    """Plain values only: scalars, tuples of floats, and tuples of records that are plain themselves."""
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        assert isinstance(value, (bool, int, float, str, tuple, type(None))), f.name
        if isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            for item in value:  # the per-agent statuses
                assert_plain(item)
        elif isinstance(value, tuple):
            assert all(isinstance(v, float) for v in value), f.name


def test_observation_holds_plain_values_only(cell):
    assert_plain(cell.advance(H))


def walk_into_the_sweeping_arm(substeps: int) -> list[CellObservation]:
    """The human walks from the aisle into the arm's sweep from place to pick while it moves at full
    speed (monitoring off; the test layout lets the walk cross the conveyor)."""
    scenario = load_scenario().with_overrides(
        {
            "safety.monitoring": False,
            "safety.substeps": substeps,
            "cell.stations.part_transfer.stand": [0.75, 0.55],
            "cell.stations.part_transfer.approach": [0.75, 1.5],
            "cell.stations.quality_inspection.stand": [0.75, 1.5],
        }
    )
    with Cell(scenario) as c:
        run_until(
            c,
            lambda o: not c.robot_states[0].busy and not c.human_states[0].busy,
            robots={0: RobotCommand("place", 0.0)},
            humans={0: HumanCommand("quality_inspection", 0.0, reach=False)},
        )
        obs = [c.advance(H, humans={0: HumanCommand("part_transfer", 3.0, reach=False)})]
        obs += [c.advance(H) for _ in range(3)]
        obs.append(c.advance(H, robots={0: RobotCommand("pick", 0.0)}))
        obs += [c.advance(H) for _ in range(12)]
        return obs


def test_sub_steps_catch_a_contact_between_cycle_samples():
    with_substeps = walk_into_the_sweeping_arm(5)
    without = walk_into_the_sweeping_arm(1)
    assert any(o.cycle_class == "collision" for o in with_substeps)
    assert not any(o.cycle_class == "collision" for o in without)
    hit = next(o for o in with_substeps if o.cycle_class == "collision")
    assert hit.min_distance <= 1e-6 and hit.substeps_measured > 1
    # Both runs end in the same state: only the sampling differs.
    assert with_substeps[-1].robots[0].tool == pytest.approx(without[-1].robots[0].tool, abs=1e-9)


def test_semaphore_widens_the_slow_down_distance(cell):
    cell.reset(0)
    cell.advance(H, robots={0: RobotCommand("pick", 0.0)})
    scales = {}
    for colour in ("green", "orange", "red"):
        obs = cell.advance(H, semaphores=[colour])
        scales[colour] = obs.robots[0].slowdown_distance - obs.robots[0].stop_distance
    assert scales["green"] < scales["orange"] < scales["red"]


def test_render_shows_the_human_with_the_semaphore(cell):
    cell.reset(0)
    red = cell.render("part_transfer", "red", 160, 120, human=0)
    green = cell.render("part_transfer", "green", 160, 120, human=0)
    assert red.shape == (120, 160, 3) and red.dtype == np.uint8
    assert red.std() > 10  # a scene, not a blank frame

    def share(img, rgb):
        return np.mean(np.all(np.abs(img.astype(int) - rgb) < 40, axis=2))

    assert share(red, (230, 25, 25)) > share(green, (230, 25, 25))
    assert share(green, (25, 204, 25)) > share(red, (25, 204, 25))
    # Rendering leaves the simulated state alone.
    assert cell.advance(H).min_distance == pytest.approx(cell.advance(H).min_distance)


def test_layout_is_data():
    moved = load_scenario().with_overrides({"cell.stations.packaging.stand": [1.75, 1.25]})
    with Cell(moved) as c:
        assert c.layout.station("packaging").stand == (1.75, 1.25)
    with pytest.raises(ScenarioError, match=r"unknown key 'cell\.stations\.welding'"):
        load_scenario().with_overrides({"cell.stations.welding": {"stand": [0, 0]}})
    far = load_scenario().with_overrides({"cell.robot_stations.pick.tool": [2.0, 0.0, 1.0]})
    with pytest.raises(ValueError, match="robot station 'pick'"):
        Cell(far)


def test_what_the_master_reads(cell):
    cell.reset(0)
    tool = cell.layout.robot_station("pick").tool
    work = cell.layout.station("part_transfer").reach
    assert cell.station_distance("pick", "part_transfer") == pytest.approx(math.dist(tool, work))
    assert cell.station_distance("pick", "part_transfer") < cell.station_distance("fasten", "packaging")
    assert not cell.human_walking_of(0)
    cell.advance(H, humans={0: HumanCommand("packaging", 1.0)})
    assert cell.human_walking_of(0)


def test_every_workflow_station_is_in_the_layout(cell):
    """The workflow names the stations where each task is done; the cell must know every one of them."""
    tasks = {k: v for k, v in load_scenario().data["workflow"]["tasks"].items() if isinstance(v, dict)}
    assert tasks
    for name, task in tasks.items():
        if task["human_station"]:
            assert cell.plan_human_path(task["human_station"], human=0) >= 0, name
        if task["robot_station"]:
            assert cell.plan_robot_task(task["robot_station"], task["robot_s"], robot=0).duration_s > 0, name


def test_records_import_without_pybullet():
    """A master or logger that only builds commands and reads observations starts no physics client."""
    code = (
        "import sys; from fatigue_auction.twin.cell import CellObservation, HumanCommand, RobotCommand; "
        "assert not [m for m in sys.modules if 'pybullet' in m or m.endswith('twin.sim')], sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_observation_fields_are_cell_wide_and_per_agent(cell):
    obs = cell.reset(0)
    assert [f.name for f in dataclasses.fields(obs)] == [
        "time_s",
        "min_distance",
        "closest_region",
        "closest_human_link",
        "closest_robot_link",
        "protective_distance",
        "cycle_class",
        "ssm_distance",
        "pfl_distance",
        "pfl_speed",
        "pfl_v_max",
        "robot_energy_j",
        "substeps_measured",
        "robots",
        "humans",
    ]
    assert len(obs.robots) == cell.n_robots and len(obs.humans) == cell.n_humans


def test_importing_the_cell_prints_nothing():
    """PyBullet's build-time banner is muted; the process's own stderr works afterwards."""
    code = "import sys, fatigue_auction.twin.sim; print('after', file=sys.stderr)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (done.stdout, done.stderr) == ("", "after\n")
