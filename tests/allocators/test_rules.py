"""The rule-based allocators, by hand and by property."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.allocators.baseline import baseline_assign
from fatigue_auction.allocators.rules import fastest_assign, threshold_assign

INF = math.inf
# Agents 0 (human), 1 (human), 2 (robot); tasks 0..2 in order 0, 1, 2.
KINDS = [0, 0, 1]
DURATIONS = [[10.0, 8.0, INF],   # human 0
             [12.0, 9.0, INF],   # human 1
             [6.0, 20.0, 5.0]]   # robot (task 2: only the robot)


def test_fastest_by_hand():
    # task 0: robot (6 s); task 1: human 0 (8 s); task 2: robot (5 s more, 11 s <= 30 s)
    assert fastest_assign([0, 1, 2], DURATIONS, [15.0, 15.0, 30.0]) == {0: [1], 1: [], 2: [0, 2]}
    # The robot's capacity left after task 0 (6 s of 8 s) keeps task 2 (5 s) off it: it waits.
    assert fastest_assign([0, 1, 2], DURATIONS, [15.0, 15.0, 8.0]) == {0: [1], 1: [], 2: [0]}
    # Task 2 first (order 2, 1, 0): too long for the robot's 2 s, but the robot is idle and has nothing yet, so
    # it takes it alone (no capacity left); task 1 to human 0 (8 s, 7 s left), task 0 then fits only human 1.
    assert fastest_assign([2, 1, 0], DURATIONS, [15.0, 15.0, 2.0], [False, False, True]) == {0: [1], 1: [0],
                                                                                           2: [2]}


def test_threshold_by_hand():
    # Human 0 rested, human 1 not: tasks go to human 0 while it has capacity, then to the robot.
    assert threshold_assign([0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0], [True, False, False]) == {
        0: [0], 1: [], 2: [1, 2]}
    # Nobody rested: the robot takes what fits its 30 s (6 + 20); task 2 (5 s more) waits.
    assert threshold_assign([0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0], [False, False, False]) == {
        0: [], 1: [], 2: [0, 1]}
    # ... and work no robot can do still goes to a tired human.
    robotless = [[10.0, 8.0], [12.0, 9.0], [6.0, INF]]
    assert threshold_assign([0, 1], robotless, KINDS, [15.0, 15.0, 30.0], [False, False, False]) == {
        0: [1], 1: [], 2: [0]}


def test_baseline_is_unchanged_by_the_shared_loop():
    rule = [0, 0, 1]
    assert baseline_assign(rule, [0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0]) == {0: [0], 1: [1], 2: [2]}


agents = st.integers(1, 4)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), n_agents=agents, n_tasks=st.integers(0, 7))
def test_every_rule_gives_each_task_once_to_an_agent_that_can_do_it_within_capacity(data, n_agents, n_tasks):
    time = st.one_of(st.just(INF), st.floats(0.5, 30.0))
    durations = [[data.draw(time) for _ in range(n_tasks)] for _ in range(n_agents)]
    capacity = [data.draw(st.floats(0.0, 40.0)) for _ in range(n_agents)]
    idle = [data.draw(st.booleans()) for _ in range(n_agents)]
    kinds = [data.draw(st.integers(0, 1)) for _ in range(n_agents)]
    rested = [data.draw(st.booleans()) for _ in range(n_agents)]
    order = [data.draw(st.floats(0.0, 100.0)) for _ in range(n_tasks)]
    task_kind = [data.draw(st.integers(0, 1)) for _ in range(n_tasks)]
    for queues in (fastest_assign(order, durations, capacity, idle),
                   threshold_assign(order, durations, kinds, capacity, rested, idle),
                   baseline_assign(task_kind, order, durations, kinds, capacity, idle)):
        given_tasks = [i for q in queues.values() for i in q]
        assert len(given_tasks) == len(set(given_tasks))
        for a, q in queues.items():
            assert all(durations[a][i] < INF for i in q)
            used = sum(durations[a][i] for i in q)
            # within capacity, or one lone task of an idle agent
            assert used <= capacity[a] + 1e-9 or (len(q) == 1 and idle[a])
