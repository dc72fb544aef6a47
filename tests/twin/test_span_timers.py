"""The compiled span timers repeat the cell's still-step timer arithmetic exactly, step after step."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.twin.cell.span_timers import clock_span, dwell_span, work_span
from fatigue_auction.twin.human_body import HumanState
from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.robot import RobotState
from fatigue_auction.twin.scenario import load_scenario

STATION = CellLayout.from_scenario(load_scenario()).stations["packaging"]
seconds = st.floats(0.0, 60.0, allow_nan=False)
steps = st.integers(0, 400)
substeps = st.integers(1, 10)
h = st.sampled_from([0.1, 0.05, 0.01, 1 / 3])


@settings(max_examples=200, deadline=None)
@given(left=seconds, h=h, n=substeps, limit=steps)
def test_dwell_span_is_the_robots_dwell_step_after_step(left, h, n, limit):
    robot = RobotState(np.zeros(6))
    robot.busy, robot.dwell_left = True, left
    done, kept = limit, None  # the step in which the dwell ends, and the dwell left before it
    for s in range(limit):
        prior = robot.dwell_left
        if robot.dwell(h / n, n):
            done, kept = s, prior
            break
    assert dwell_span(left, h / n, n, limit) == (done, robot.dwell_left if kept is None else kept)


@settings(max_examples=200, deadline=None)
@given(worked=seconds, left=seconds, h=h, n=substeps, limit=steps)
def test_work_span_is_the_humans_work_timers_step_after_step(worked, left, h, n, limit):
    human = HumanState("packaging", STATION)
    human.worked, human.dwell_left = worked, left
    done = limit
    for s in range(limit):
        w, x, finished = human.work_timers(h / n, n)
        if finished:
            done = s
            break
        human.worked, human.dwell_left = w, x
    assert work_span(worked, left, h / n, n, limit) == (done, human.worked, human.dwell_left)


@given(t=seconds, h=h, k=steps)
def test_clock_span_adds_step_after_step(t, h, k):
    expected = t
    for _ in range(k):
        expected += h
    assert clock_span(t, h, k) == expected
