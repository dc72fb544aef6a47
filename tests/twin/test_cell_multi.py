"""A cell with several robots and humans: per-agent observations, distances, reach and scenario checks."""

from __future__ import annotations

import math
from itertools import pairwise

import pytest

from fatigue_auction.twin.cell import Cell, CellObservation, HumanCommand, RobotCommand
from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.safety import slowdown_distance, speed_scale, stop_distance
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

H = 0.1
# The shared two-by-two layout (conftest), with human 0 supervising at the HMI, far from both arms, while
# human 1 packs next to robot 1. A slower arm (20 % of the joint limits) and quicker stops shrink the
# separation distances (stop 0.5 m, slow-down 1.0 m), so that only the human next to an arm slows it.
APART_AND_SLOW = {
    "cell.human_starts": ["hmi_supervision", "packaging"],
    "cell.speed_fraction": 0.2,
    "safety.stop_times_s": [0.0, 0.05, 0.1],
    "safety.stop_distances_m": [0.0, 0.01, 0.03],
}


@pytest.fixture(scope="module")
def scenario(two_by_two):
    """The scenario of this module's cells, with ``extra`` overrides."""
    return lambda **extra: two_by_two.with_overrides({**APART_AND_SLOW, **extra})


@pytest.fixture(scope="module")
def cell(scenario):
    with Cell(scenario()) as c:
        yield c


def brute_force(cell: Cell, i: int) -> tuple[float, int]:
    """Robot ``i``'s distance to the nearest human in the scene's poses, every link pair queried."""
    robot = cell.robots[i]
    best = (math.inf, -1)
    for j, o in enumerate(cell.avatars):
        for a in robot.collision_links:
            for b in o.collision_links:
                d = cell.sim.closest(robot.name, a, o.name, b, 100.0)[0]
                best = min(best, (d, j))
    return best


def test_agent_counts_bodies_and_reach(cell):
    assert (cell.n_robots, cell.n_humans) == (2, 2)
    assert {"robot", "robot1", "human", "human1", "pedestal", "pedestal1"} <= set(cell.sim.names())
    assert cell.robot_can_reach(0, "place") and not cell.robot_can_reach(0, "fasten")
    assert cell.robot_can_reach(1, "fasten") and not cell.robot_can_reach(1, "tray_loading")
    assert cell.robot_can_reach(1, "home")
    with pytest.raises(KeyError, match="unknown robot station 'weld'"):
        cell.robot_can_reach(1, "weld")
    with pytest.raises(IndexError, match="robot index 2"):
        cell.robot_can_reach(2, "pick")


def test_a_station_out_of_a_robots_reach_is_not_plannable(cell):
    cell.reset(0)
    with pytest.raises(ValueError, match=r"robot 1 cannot plan robot station 'tray_loading'.*out of reach"):
        cell.plan_robot_task("tray_loading", 1.0, robot=1)
    with pytest.raises(ValueError, match="robot 0 cannot plan robot station 'fasten'"):
        cell.plan_robot_task("place", 1.0, start="fasten", robot=0)
    with pytest.raises(ValueError, match="robot 1 cannot plan robot station 'pick'"):
        cell.advance(H, robots={0: RobotCommand("pick", 0.0), 1: RobotCommand("pick", 0.0)})
    assert [r.station for r in cell.advance(H).robots] == ["home", "home"]  # a rejected command set changes nothing
    # The reachable ones plan from each robot's own base: the same joint-space move costs differ.
    near = cell.plan_robot_task("fasten", 0.0, robot=1)
    assert near.start == "home" and 0 < near.travel_s < 5 and near.travel_energy_j > 0
    assert cell.plan_robot_task("place", 0.0, robot=0).travel_s > 0


def run(cell: Cell, cycles: int, **first) -> list[CellObservation]:
    out = [cell.advance(H, **first)]
    out += [cell.advance(H) for _ in range(cycles - 1)]
    return out


def test_the_human_next_to_robot_1_slows_robot_1_only(scenario):
    with Cell(scenario(**{"safety.substeps": 1})) as c:
        c.reset(0)
        obs = run(
            c,
            25,
            robots={0: RobotCommand("place", 0.0), 1: RobotCommand("fasten", 0.0)},
            humans={1: HumanCommand("packaging", 30.0)},
        )
        p = c.safety
        for prev, o in pairwise(obs):
            r0, r1 = o.robots
            assert r0.speed_scale == 1.0 and r0.cycle_class == "safe"
            assert r1.closest_human == 1
            # Robot 1's speed comes from its distance to human 1 at the end of the last step.
            v = c.motion("home", "fasten", robot=1).peak_speed
            assert r1.speed_scale == speed_scale(prev.robots[1].min_distance, v, "green", p)
            assert not hasattr(o, "speed_scale") and not hasattr(o, "robot_tool")  # agent fields: o.robots only
            assert o.min_distance == min(r0.min_distance, r1.min_distance)
            assert o.robot_energy_j == pytest.approx(r0.energy_j + r1.energy_j)
            assert o.cycle_class == r1.cycle_class
        assert all(o.robots[1].speed_scale < 1.0 for o in obs[1:])
        assert obs[-1].robots[1].cycle_class == "throttled"
        assert obs[-1].humans[1].working and obs[-1].humans[0].station == "hmi_supervision"
        assert obs[-1].robots[0].tool == pytest.approx(c.layout.robot_station("place").tool, abs=1e-4)
        # With one instant per step, each robot's distance is the brute-force minimum over both humans.
        for i in range(2):
            d, j = brute_force(c, i)
            assert obs[-1].robots[i].min_distance == pytest.approx(d, abs=1e-9)
            assert obs[-1].robots[i].closest_human == j


def test_every_humans_semaphore_counts(scenario):
    with Cell(scenario()) as c:
        c.reset(0)
        c.advance(H, robots={1: RobotCommand("fasten", 0.0)})
        o = c.advance(H, semaphores=["green", "red"])
        r1 = o.robots[1]
        assert r1.closest_human == 1
        assert r1.slowdown_distance == pytest.approx(r1.stop_distance + 0.5 + 0.6)  # red widening
        with pytest.raises(ValueError, match="one colour per human"):
            c.advance(H, semaphores=["green"])
        with pytest.raises(ValueError, match="semaphore"):
            c.advance(H, semaphores=["green", "blue"])


def test_a_tired_human_further_away_still_slows_the_robot(scenario):
    """Each human imposes its own limit and the robot obeys the strictest: a red human beyond the
    green one, inside its own widened band, is the one that slows the arm."""
    with Cell(scenario()) as c:
        p = c.safety
        c.reset(0)
        c.advance(H, robots={1: RobotCommand("fasten", 0.0)})
        v = c.motion("home", "fasten", robot=1).peak_speed
        green_band = slowdown_distance(stop_distance(v, p), "green", p)
        near_green, far_red = green_band + 0.05, green_band + 0.2
        assert speed_scale(near_green, v, "green", p) == 1.0 and speed_scale(far_red, v, "red", p) < 1.0
        c.separation.last[1] = [near_green, far_red]  # as if measured at the end of the last step
        o = c.advance(H, semaphores=["green", "red"])
        assert o.robots[1].speed_scale == speed_scale(far_red, v, "red", p)
        assert o.robots[1].slowdown_distance == pytest.approx(o.robots[1].stop_distance + 0.5 + 0.6)


def test_commands_by_index(cell):
    cell.reset(0)
    with pytest.raises(TypeError, match="robot"):  # no agent-0 shorthand: every command names its agent
        cell.advance(H, robot=RobotCommand("pick", 0.0))
    with pytest.raises(IndexError, match="human index 2"):
        cell.advance(H, humans={2: HumanCommand("packaging", 1.0)})
    walk = cell.plan_human_path("quality_inspection", human=1)
    start = cell.layout.station("packaging").stand
    path = cell.layout.walking_path(start, "quality_inspection", "packaging")
    assert walk == pytest.approx(sum(math.dist(a, b) for a, b in pairwise(path)) / 1.3)
    o = cell.advance(H, humans={0: HumanCommand("tray_loading", 1.0), 1: HumanCommand("quality_inspection", 1.0)})
    assert cell.human_walking_of(0) and cell.human_walking_of(1) and o.humans[0].walking and o.humans[1].walking
    assert o.humans[0].station == "tray_loading" and o.humans[1].station == "quality_inspection"
    assert o.humans[0].position == (*cell.human_states[0].xy, cell.layout.human_body.pelvis_height)


def test_two_by_two_is_deterministic(scenario):
    def episode() -> list[CellObservation]:
        with Cell(scenario()) as c:
            c.reset(5)
            script = {
                0: dict(
                    robots={0: RobotCommand("pick", 0.5), 1: RobotCommand("fasten", 1.0)},
                    humans={0: HumanCommand("part_transfer", 1.5), 1: HumanCommand("packaging", 2.0)},
                ),
                20: dict(robots={0: RobotCommand("place", 0.3)}, humans={1: HumanCommand("quality_inspection", 1.0)}),
                35: dict(robots={1: RobotCommand("home", 0.0)}, semaphores=["orange", "red"]),
            }
            return [c.advance(H, **script.get(k, {})) for k in range(50)]

    first = episode()
    assert first == episode()
    assert {o.robots[1].station for o in first} == {"fasten", "home"}


def test_render_with_several_humans(cell):
    image = cell.render("part_transfer", "orange", 80, 60, human=0)
    assert image.shape == (60, 80, 3) and image.std() > 10

    def second_step(render: bool) -> CellObservation:
        cell.reset(0)
        cell.advance(H, robots={1: RobotCommand("fasten", 0.0)}, humans={1: HumanCommand("quality_inspection", 1.0)})
        if render:
            cell.render("tray_loading", "red", 80, 60, human=0)
        return cell.advance(H)

    assert second_step(True) == second_step(False)  # rendering leaves the simulated state alone


def test_scenario_errors_name_the_key():
    def layout(**overrides):
        return CellLayout.from_scenario(load_scenario().with_overrides(overrides))

    with pytest.raises(ScenarioError, match=r"cell\.robot_bases: lists 1 base\(s\) but agents.robots = 2"):
        layout(**{"agents.robots": 2})
    with pytest.raises(ScenarioError, match=r"cell\.human_starts: lists 1 station\(s\) but agents.humans = 3"):
        layout(**{"agents.humans": 3})
    with pytest.raises(ScenarioError, match=r"cell\.human_starts\[1\]: must name a human station"):
        layout(**{"agents.humans": 2, "cell.human_starts": ["packaging", "canteen"]})
    with pytest.raises(ScenarioError, match=r"cell\.human_starts\[1\]: 'packaging' is human 0's start"):
        layout(**{"agents.humans": 2, "cell.human_starts": ["packaging", "packaging"]})
    with pytest.raises(ScenarioError, match=r"cell\.robot_bases\[1\]: pedestal overlaps robot_bases\[0\]"):
        layout(**{"agents.robots": 2, "cell.robot_bases": [[0.0, 0.0, 0.75], [0.3, 0.1, 0.75]]})
    with pytest.raises(ScenarioError, match=r"cell\.robot_bases\[0\]: must have 3 entries"):
        layout(**{"cell.robot_bases": [[0.0, 0.75]]})
    with pytest.raises(ScenarioError, match=r"agents\.robots: the robot cell needs an integer >= 1"):
        layout(**{"agents.robots": 0})
    # A longer list than the agents is a layout with room for more: the first entries are used.
    roomy = layout(**{"cell.robot_bases": [[0.0, 0.0, 0.75], [1.2, 0.0, 0.75]]})
    assert roomy.robot_bases[0] == (0.0, 0.0, 0.75) and list(roomy.obstacles()).count("pedestal1") == 0


def test_planning_between_steps_leaves_the_measured_state_alone():
    """Planning a new motion poses the arm in the simulator; the next step must still measure the arm
    where it really is (a fresh cell without the planning call gives the same observation)."""

    def step(plan_first: bool) -> CellObservation:
        with Cell() as c:
            c.reset(0)
            for _ in range(3):
                c.advance(H, humans={0: HumanCommand("part_transfer", 30.0)} if _ == 0 else None)
            if plan_first:
                c.plan_robot_task("fasten", 1.0, start="tray_loading", robot=0)  # uncached: runs inverse dynamics
            return c.advance(H)

    assert step(True) == step(False)


def test_speed_scales_are_computed_once_per_distance_speed_and_colour(cell, monkeypatch):
    """The cell remembers speed_scale's answers (a pure function of the distance, the speed and the colour
    under its [safety]): asked again, it computes nothing; the memo starts afresh when full."""
    from fatigue_auction.twin.cell import core

    computed: list[tuple] = []

    def counted(distance, v_r, colour, p):
        computed.append((distance, v_r, colour))
        return speed_scale(distance, v_r, colour, p)

    monkeypatch.setattr(core, "speed_scale", counted)
    monkeypatch.setattr(core, "SCALE_MEMO", 3)
    monkeypatch.setattr(cell, "_scales", {})
    p = cell.safety
    slow = slowdown_distance(stop_distance(0.8, p), "green", p)
    asks = [(slow - 0.1, 0.8, "green"), (slow - 0.1, 0.8, "red"), (slow + 0.1, 0.8, "green"), (slow - 0.1, 0.8, "red")]
    got = [cell._speed_scale(*a) for a in asks]
    assert got == [speed_scale(*a, p) for a in asks]
    assert 0.0 < got[1] < got[0] < got[2] == 1.0  # (a red semaphore slows the arm more)
    assert computed == asks[:3]  # the fourth was the second's
    cell._speed_scale(0.3, 0.8, "green")  # a fourth distinct key: the full memo starts afresh
    assert len(cell._scales) == 1
