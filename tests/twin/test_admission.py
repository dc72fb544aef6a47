"""The shield's plans as the master executes them: a task's load is on during the steps at whose start the cell
reports its human working, and the admission's plan loads exactly those steps."""

from __future__ import annotations

import pytest

from fatigue_auction.twin.admission import loaded_steps, timeline
from fatigue_auction.twin.cell import HumanCommand

H = 0.1


def test_a_task_loads_the_steps_that_start_after_its_walk_and_before_its_work_ends():
    # The issue's task: walk 2.69 s, 34.26 s of work, dispatched now. The load is set at the first step
    # starting at or after 2.69 s (27, t = 2.7 s) and kept while the work is not done at a step's start: the
    # work ends at 36.95 s, inside step 369, so steps 27..369 are loaded (34.3 s, not 34.26 s from 2.69 s).
    assert loaded_steps(0, 2.69, 2.69 + 34.26, H) == (27, 370)
    # A task queued after another starts where the other's load ends (step 370 here: walk 1.0 s, work 10 s).
    assert loaded_steps(370, 370 * H + 1.0, 370 * H + 11.0, H) == (380, 481)
    # A boundary on (or within a millionth of a step of) a grid time counts on the loaded side.
    assert loaded_steps(0, 1.0, 3.0, H) == (10, 31)
    assert loaded_steps(0, 1.0 - 1e-9, 3.0 - 1e-9, H) == (10, 31)
    assert loaded_steps(0, 1.0 + 1e-9, 3.0 + 1e-9, H) == (10, 31)
    # No walk: the load starts at once; no work: nothing is loaded, and the next task starts after the walk.
    assert loaded_steps(5, 0.5, 0.75, H) == (5, 8)
    assert loaded_steps(0, 2.05, 2.05, H) == (21, 21)


@pytest.mark.parametrize("station, dwell", [("quality_inspection", 34.26), ("packaging", 7.77)])
def test_the_plan_loads_the_steps_the_master_would(cell, station, dwell):
    """Two independent paths: the steps at whose start the cell reports the human working (where
    ``Floor.load_changes`` sets the task's loads) and :func:`loaded_steps` from the walk and the work: at
    dispatch, and at every step after it from the cell's own account of what is left (walking, then working)."""
    cell.reset(0)
    walk = cell.plan_human_path(station, human=0)
    assert walk > 0.5  # (the human starts elsewhere: the plan has a walk)
    left = [(walk, dwell)]  # at the start of step k: what the cell has left of the command
    working = [cell.advance(H, humans={0: HumanCommand(station, dwell)}).humans[0].working]
    while len(working) < round((walk + dwell) / H) + 20:
        left.append(cell.human_time_left(0))
        working.append(cell.advance(H).humans[0].working)
    # working[k - 1] is what the cycle at step k observes: its load is on in step k exactly then
    loaded = [k for k in range(1, len(working) + 1) if working[k - 1]]
    assert loaded == list(range(*loaded_steps(0, walk, walk + dwell, H)))
    assert 0.0 < left[5][0] < walk and left[-1] == (0.0, 0.0)  # walking at 0.5 s; done at the end
    for k, (walking_s, work_s) in enumerate(left):
        first, end = loaded_steps(0, walking_s, walking_s + work_s, H)
        assert [j - k for j in loaded if j >= k] == list(range(first, end)), k


def test_the_issues_task_crosses_an_off_grid_plans_peak_and_not_the_plans_own(cell):
    """The issue's reproduction in small: a tired trunk (human0's load factor 1.2 on the task's trunk load 0.15)
    given 34.26 s of work at a station. The former plan (the load from now + walk for exactly the work, then 1 s
    of rest) peaks below what the master then executes (the load on whole steps, from the cell's working
    flag), so a limit at that peak would have been crossed; the plan on the grid, with the rest after it
    until the rise has passed, peaks exactly where the execution does."""
    from fatigue_auction.fmus.build import fmu_path
    from fatigue_auction.fmus.peaks import plan_peaks
    from fatigue_auction.fmus.unit import FatigueUnit

    load, dwell, station = 0.15 * 1.2, 34.26, "packaging"  # (walk 2.69 s, as in the issue)
    cell.reset(0)
    walk = cell.plan_human_path(station, human=0)
    working = [cell.advance(H, humans={0: HumanCommand(station, dwell)}).humans[0].working]
    while len(working) < round((walk + dwell) / H) + 10:
        working.append(cell.advance(H).humans[0].working)
    with FatigueUnit(fmu_path("3ccr", 2), parameters={"region": "trunk", "fatigue_offset": 0.2}) as unit:
        unit.set_load(load)
        for _ in range(2000):  # 200 s of work, then 20 s of rest: mid-shift
            unit.step(H)
        unit.set_load(0.0, rest=True)
        for _ in range(200):
            unit.step(H)
        (former,) = plan_peaks(unit, [[(0.0, walk), (load, dwell), (0.0, 1.0)]], H)
        first, end = loaded_steps(0, walk, walk + dwell, H)
        (on_grid,) = plan_peaks(unit, [[(0.0, first * H), (load, (end - first) * H)]], H, 600.0)
        # The master's execution: step k under the load exactly when the cycle at step k sees the human working.
        snap = unit.snapshot()
        executed = [unit.fatigue]
        for k in range(len(working) + 600):
            on = k >= 1 and k <= len(working) and working[k - 1]
            unit.set_load(load if on else 0.0, rest=not on)
            executed.append(unit.step(H))
        unit.restore(snap)
    assert max(executed) > former  # a limit at the former plan's peak: admitted, then crossed
    assert on_grid == pytest.approx(max(executed), abs=1e-12)


def test_timeline_takes_the_largest_load_where_windows_overlap():
    a, b = {"trunk": 0.15}, {"trunk": 0.1, "grip": 0.2}
    assert timeline([], H) == []
    assert timeline([(3, 10, a)], H) == [(pytest.approx(0.3), a, pytest.approx(0.7))]
    assert timeline([(3, 10, a), (12, 15, b)], H) == [
        (pytest.approx(0.3), a, pytest.approx(0.7)),
        (pytest.approx(0.2), b, pytest.approx(0.3)),
    ]
    assert timeline([(3, 10, a), (8, 15, b)], H) == [
        (pytest.approx(0.3), a, pytest.approx(0.5)),
        (0.0, {"trunk": 0.15, "grip": 0.2}, pytest.approx(0.2)),
        (0.0, b, pytest.approx(0.5)),
    ]


def test_a_later_task_is_loaded_from_its_earliest_start_to_its_latest_end():
    """A two-task plan of an idle human: the first task's work lasts between that of a human at the fatigue floor
    (0.2) and at the limit, so the second may start anywhere between; its load covers both, and where it may
    overlap the first's the larger load holds. By hand from the floor's own work times."""
    import math

    from fatigue_auction.twin.master import Episode, EpisodeOptions
    from fatigue_auction.twin.scenario import load_scenario

    scenario = load_scenario("shift").with_overrides({"shield.threshold": 0.27})
    ep = Episode(scenario, EpisodeOptions(method="paper+shield", seed=1, cycles=10))
    ep._open()
    try:
        adm, floor = ep.allocation._admission, ep.floor
        assert adm is not None and adm.fatigue_floor == 0.2
        a = floor.agents[0]
        first_loads, second_loads = {"trunk": 0.15}, {"trunk": 0.1, "grip": 0.2}
        (plan,) = adm.plans(0, 0.0, [[(2.69, first_loads, 30.0), (1.0, second_loads, 20.0)]])
        short, long = floor.work_s(a, 30.0, 0.2), floor.work_s(a, 30.0, 0.26)
        assert long - short > 1.0  # (human0 is slow: the second task's walk may overlap the first's work)
        end_first = math.ceil((2.69 + long) / H)
        earliest = math.ceil((2.69 + short) / H)  # the second task's earliest start
        first_second = math.ceil(earliest + 1.0 / H)
        end_second = math.ceil(end_first + (1.0 + floor.work_s(a, 20.0, 0.26)) / H)
        assert 27 < first_second < end_first
        assert plan == [
            (pytest.approx(2.7), first_loads, pytest.approx((first_second - 27) * H)),
            (0.0, {"trunk": 0.15, "grip": 0.2}, pytest.approx((end_first - first_second) * H)),
            (0.0, second_loads, pytest.approx((end_second - end_first) * H)),
        ]
    finally:
        ep.close()
