"""The cell's shortcuts give the answers of the long way: still agents, culled pairs, box bounds, memos."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.twin import distance
from fatigue_auction.twin.cell import Cell, FastPaths, HumanCommand, RobotCommand
from fatigue_auction.twin.geometry import segment_box_distance

H = 0.1


def scripted(cell: Cell) -> list:
    """Robots shuttle with dwells, humans walk, reach and idle near them."""
    robots = ["pick", "place", "fasten"]
    humans = ["part_transfer", "quality_inspection", "tray_loading"]
    obs = [cell.reset(0)]
    r_at, h_at = [0] * cell.n_robots, [0] * cell.n_humans
    robot_cmds = {
        i: RobotCommand(robots[i % 3], 0.6) for i in range(cell.n_robots) if cell.robot_can_reach(i, robots[i % 3])
    }
    human_cmds = {j: HumanCommand(humans[j], 1.2, reach=True) for j in range(cell.n_humans)}
    for k in range(160):
        colours = ["green" if (k // 40) % 2 == 0 else "red"] * cell.n_humans
        o = cell.advance(H, robots=robot_cmds, humans=human_cmds, semaphores=colours)
        obs.append(o)
        robot_cmds, human_cmds = {}, {}
        for i, r in enumerate(o.robots):
            if r.done and k < 120:  # then idle: still robots with moving or idle humans
                r_at[i] += 1
                station = robots[(i + r_at[i]) % 3]
                if cell.robot_can_reach(i, station):
                    robot_cmds[i] = RobotCommand(station, 0.6)
        for j, hu in enumerate(o.humans):
            if hu.done and k < 140:
                h_at[j] += 1
                human_cmds[j] = HumanCommand(humans[(j + h_at[j]) % 3], 1.2, reach=h_at[j] % 2 == 0)
    return obs


def test_still_agents_give_the_full_paths_observations(one_and_two_by_two):
    scenario = one_and_two_by_two
    with Cell(scenario) as cell:
        fast = scripted(cell)
    # The long way: no agent counts as still.
    with Cell(scenario, fast_paths=FastPaths.none()) as cell:
        full = scripted(cell)
    assert [dataclasses.replace(o, substeps_measured=0) for o in fast] == [
        dataclasses.replace(o, substeps_measured=0) for o in full
    ]
    # The shortcuts did skip work: steps with nothing measured, and fewer measurements overall.
    assert sum(o.substeps_measured == 0 for o in fast) > 20
    assert sum(o.substeps_measured for o in fast) < sum(o.substeps_measured for o in full)
    assert {o.cycle_class for o in fast} >= {"safe", "throttled"}


def random_run(cell: Cell, seed: int, steps: int = 300) -> tuple[list[str], list[str], list]:
    """Random commands (dwells ending at any sub-step, reaching or not), steps and colours; every observation
    and every agent's timers after each step, as text (bit for bit: repr of floats is exact), and the
    observations the still-step shortcut answered."""
    rng = random.Random(seed)
    robots, humans = ["pick", "place", "fasten"], ["part_transfer", "quality_inspection", "tray_loading"]
    dwells = [0.0, 0.013, 0.05, 0.137, 0.6, 1.1]
    obs, timers, still = [repr(cell.reset(0))], [], []
    o = None
    for k in range(steps):
        robot_cmds = {
            i: RobotCommand(rng.choice(robots), rng.choice(dwells))
            for i in range(cell.n_robots)
            if (o is None or not o.robots[i].active) and rng.random() < 0.06
        }
        robot_cmds = {i: c for i, c in robot_cmds.items() if cell.robot_can_reach(i, c.station)}
        human_cmds = {
            j: HumanCommand(rng.choice(humans), rng.choice(dwells), reach=rng.random() < 0.5)
            for j in range(cell.n_humans)
            if (o is None or not o.humans[j].working) and rng.random() < 0.06
        }
        colours = [rng.choice(["green", "orange", "red"]) if k % 30 == 0 else "green"] * cell.n_humans
        taken = cell.still_steps_taken
        o = cell.advance(rng.choice([0.1, 0.1, 0.05, 0.13]), robots=robot_cmds, humans=human_cmds, semaphores=colours)
        if cell.still_steps_taken > taken:
            still.append(o)
        obs.append(repr(o))
        timers.append(
            repr(
                [(r.t, r.dwell_left, r.busy) for r in cell.robot_states]
                + [(hu.s, hu.worked, hu.dwell_left, hu.busy) for hu in cell.human_states]
            )
        )
    return obs, timers, still


def test_still_steps_give_the_long_ways_observations_and_timers(one_and_two_by_two):
    scenario = one_and_two_by_two
    with Cell(scenario) as cell:
        runs = [random_run(cell, seed) for seed in (1, 2, 3)]
    with Cell(scenario, fast_paths=FastPaths(still_steps=False)) as cell:
        long_way = [random_run(cell, seed) for seed in (1, 2, 3)]
        assert cell.still_steps_taken == 0
    assert [run[:2] for run in long_way] == [run[:2] for run in runs]
    # The still path was taken often, and for robots and humans whose work ended during the step.
    kept = [o for run in runs for o in run[2]]
    assert len(kept) > 60
    assert any(r.done for o in kept for r in o.robots) and any(hu.done for o in kept for hu in o.humans)


def box_distance_sampled(p0, p1, half, n=4001):
    t = np.linspace(0.0, 1.0, n)[:, None]
    gap = np.maximum(np.abs(p0 + t * (p1 - p0)) - half, 0.0)
    return float(np.sqrt((gap**2).sum(1)).min())


def test_segment_box_distance_known_answers():
    half = np.array([0.1, 0.2, 0.3])
    ts = np.empty(8)
    # Through the box; a point in front of a face; a segment parallel to a face; one beyond an edge.
    assert segment_box_distance(np.array([-1.0, 0, 0]), np.array([1.0, 0, 0]), half, ts) == 0.0
    assert segment_box_distance(np.array([0.5, 0, 0]), np.array([0.5, 0, 0]), half, ts) == pytest.approx(0.4)
    assert segment_box_distance(np.array([0.0, -1, 0.5]), np.array([0.0, 1, 0.5]), half, ts) == pytest.approx(0.2)
    edge = segment_box_distance(np.array([0.4, 0.6, -1]), np.array([0.4, 0.6, 1]), half, ts)
    assert edge == pytest.approx(np.hypot(0.3, 0.4))


@settings(max_examples=200, deadline=None)
@given(
    half=st.lists(st.floats(0.01, 0.5), min_size=3, max_size=3),
    p0=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    p1=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
)
def test_segment_box_distance_is_the_minimum_over_the_segment(half, p0, p1):
    half, p0, p1 = np.array(half), np.array(p0), np.array(p1)
    d = segment_box_distance(p0, p1, half, np.empty(8))
    sampled = box_distance_sampled(p0, p1, half)
    # Never above any point's distance; sampling overshoots the minimum by at most the sample spacing.
    assert d <= sampled + 1e-12
    assert d >= sampled - np.linalg.norm(p1 - p0) / 4000 - 1e-12


def test_a_batch_bounds_every_instant_as_alone(cell):
    """Each row of a multi-instant batch has the minimum of that instant computed on its own and only lower
    bounds; an instant with both bodies posed as at the next one has that instant's row."""
    sep = cell.separation
    mon = sep.monitor(0, 0)
    arm, avatar = cell.robots[0], cell.avatars[0]
    rng = np.random.default_rng(3)
    for trial in range(20):
        q = np.tile(rng.uniform(-1.0, 1.0, 6), (5, 1))
        q[:3, 5] += rng.uniform(-0.3, 0.3, 3)  # the wrist roll moves until instant 2, then holds
        walk = [avatar.walking((0.2 + 0.05 * k, 0.75), 0.3, 0.1 * k) for k in range(3)]
        postures = walk + [walk[-1]] * 2  # the human holds still from instant 2
        robot = sep.robot_batch(0, list(q))
        human = sep.human_batch(0, postures)
        bound, lowest = mon.bounds(robot, human)
        for k in range(5):
            _, low = mon.bounds(tuple(a[k : k + 1] for a in robot), tuple(a[k : k + 1] for a in human))
            assert lowest[k] == low[0] == bound[k].min()
        assert np.array_equal(bound[3], bound[4]), trial  # instants 3 and 4: both bodies hold their poses
        # Lower bounds against PyBullet at every instant.
        for k in range(5):
            arm.set_configuration(q[k])
            avatar.apply(postures[k])
            exact = [
                cell.sim.closest("robot", i, "human", j, 100.0)[0]
                for i in arm.collision_links
                for j in avatar.collision_links
            ]
            assert np.all(bound[k] <= np.array(exact) + 1e-7)
    cell.scene.forget()


def test_exact_candidates_are_the_bounds_below_the_limit_in_order():
    bound = np.array([0.5, 0.2, 0.9, 0.2, 0.3, 0.1])
    assert distance._below(bound, 0.35, 5).tolist() == [1, 3, 4]  # ties by index, the skipped one left out
    assert distance._below(bound, 0.05, 5).tolist() == []


def test_human_keeps_its_standing_and_full_blend_postures(cell):
    o = cell.avatars[0]
    a = o.standing((0.5, 0.8), 0.3)
    assert o.standing((0.5, 0.8), 0.3) is a
    b = o.standing((0.5, 0.9), 0.3)
    assert b is not a and b.pelvis[1] == 0.9 and b.joints == a.joints
    reach = o.reaching(cell.layout.station("part_transfer"))
    full = o.blend(b, reach, 1.0)
    assert o.blend(b, reach, 3.0) is full  # clamped to 1: the same posture object
    assert full.joints == tuple(x + (y - x) * 1.0 for x, y in zip(b.joints, reach.joints, strict=True))
    half = o.blend(b, reach, 0.5)
    assert half.joints == tuple(x + (y - x) * 0.5 for x, y in zip(b.joints, reach.joints, strict=True))


def test_moves_planned_ahead_are_the_moves_planned_on_demand(monkeypatch):
    from fatigue_auction.twin import robot

    with Cell() as ahead:
        ahead.plan_moves()
        arm = ahead._arms[0]
        stations = list(arm.q_station)
        assert len(stations) > 2 and set(arm.motions) == {(a, b) for a in stations for b in stations}
        monkeypatch.setattr(robot, "_MOTIONS", {})  # plan afresh, not from the process's moves
        with Cell() as fresh:
            for a, b in [(stations[0], stations[1]), (stations[-1], stations[1]), (stations[1], stations[1])]:
                planned = ahead.plan_robot_task(b, 3.0, a, robot=0)
                on_demand = fresh.plan_robot_task(b, 3.0, a, robot=0)
                assert planned == on_demand and fresh._arms[0].motions[(a, b)] is not arm.motions[(a, b)]


def test_records_filled_in_one_step_are_the_dataclasses_own(cell):
    cell.reset(0)
    still = cell.advance(H)
    moving = cell.advance(H, robots={0: RobotCommand("pick", 0.5)}, humans={0: HumanCommand("tray_loading", 1.0)})
    assert moving.substeps_measured > 0 and still.substeps_measured == 0
    for record in (still, moving, *moving.robots, *moving.humans):
        assert list(vars(record)) == [f.name for f in dataclasses.fields(record)]
        assert dataclasses.replace(record) == record  # (replace builds one through __init__)
