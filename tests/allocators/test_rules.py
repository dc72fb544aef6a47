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
DURATIONS = [
    [10.0, 8.0, INF],  # human 0
    [12.0, 9.0, INF],  # human 1
    [6.0, 20.0, 5.0],
]  # robot (task 2: only the robot)


def test_fastest_by_hand():
    # task 0: robot (6 s); task 1: human 0 (8 s); task 2: robot (5 s more, 11 s <= 30 s)
    assert fastest_assign([0, 1, 2], DURATIONS, [15.0, 15.0, 30.0]) == {0: [1], 1: [], 2: [0, 2]}
    # The robot's capacity left after task 0 (6 s of 8 s) keeps task 2 (5 s) off it: it waits.
    assert fastest_assign([0, 1, 2], DURATIONS, [15.0, 15.0, 8.0]) == {0: [1], 1: [], 2: [0]}
    # Task 2 first (order 2, 1, 0): too long for the robot's 2 s, but the robot is idle and has nothing yet, so
    # it takes it alone (no capacity left); task 1 to human 0 (8 s, 7 s left), task 0 then fits only human 1.
    assert fastest_assign([2, 1, 0], DURATIONS, [15.0, 15.0, 2.0], [False, False, True]) == {0: [1], 1: [0], 2: [2]}


def test_threshold_by_hand():
    # Human 0 rested, human 1 not: tasks go to human 0 while it has capacity, then to the robot.
    assert threshold_assign([0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0], [True, False, False]) == {
        0: [0],
        1: [],
        2: [1, 2],
    }
    # Nobody rested: the robot takes what fits its 30 s (6 + 20); task 2 (5 s more) waits.
    assert threshold_assign([0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0], [False, False, False]) == {
        0: [],
        1: [],
        2: [0, 1],
    }
    # ... and work no robot can do still goes to a tired human.
    robotless = [[10.0, 8.0], [12.0, 9.0], [6.0, INF]]
    assert threshold_assign([0, 1], robotless, KINDS, [15.0, 15.0, 30.0], [False, False, False]) == {
        0: [1],
        1: [],
        2: [0],
    }


def test_baseline_is_unchanged_by_the_shared_loop():
    rule = [0, 0, 1]
    assert baseline_assign(rule, [0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0]) == {0: [0], 1: [1], 2: [2]}


agents = st.integers(1, 4)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), n_agents=agents, n_tasks=st.integers(0, 7))
def test_every_rule_gives_each_task_once_to_an_agent_that_can_do_it_within_capacity(data, n_agents, n_tasks):
    """Also with pairs of a human and a robot as options (fastest, baseline): a task given to a pair is in both
    of its agents' queues, recorded as joint, and uses both agents' capacity; every other task is in one queue."""
    time = st.one_of(st.just(INF), st.floats(0.5, 30.0))
    kinds = [data.draw(st.integers(0, 1)) for _ in range(n_agents)]
    all_pairs = [(h, r) for h in range(n_agents) for r in range(n_agents) if kinds[h] == 0 and kinds[r] == 1]
    pairs = data.draw(st.lists(st.sampled_from(all_pairs), unique=True)) if all_pairs else []
    durations = [[data.draw(time) for _ in range(n_tasks)] for _ in range(n_agents + len(pairs))]
    capacity = [data.draw(st.floats(0.0, 40.0)) for _ in range(n_agents)]
    idle = [data.draw(st.booleans()) for _ in range(n_agents)]
    rested = [data.draw(st.booleans()) for _ in range(n_agents)]
    order = [data.draw(st.floats(0.0, 100.0)) for _ in range(n_tasks)]
    task_kind = [data.draw(st.integers(0, 2 if pairs else 1)) for _ in range(n_tasks)]
    fastest_joint: dict[int, tuple[int, int]] = {}
    baseline_joint: dict[int, tuple[int, int]] = {}
    for queues, joint in (
        (fastest_assign(order, durations, capacity, idle, pairs, fastest_joint), fastest_joint),
        (threshold_assign(order, durations[:n_agents], kinds, capacity, rested, idle), {}),
        (baseline_assign(task_kind, order, durations, kinds, capacity, idle, pairs, baseline_joint), baseline_joint),
    ):
        assert set(queues) == set(range(n_agents))
        given_tasks = [i for q in queues.values() for i in q]
        # a joint task twice (its human's queue and its robot's), every other task once
        assert sorted(given_tasks) == sorted([*set(given_tasks), *joint])
        for i, (h, r) in joint.items():
            assert (h, r) in pairs and i in queues[h] and i in queues[r]
        for a, q in queues.items():
            option = {i: n_agents + pairs.index(joint[i]) if i in joint else a for i in q}
            assert all(durations[option[i]][i] < INF for i in q)
            used = sum(durations[option[i]][i] for i in q)
            # within capacity, or one lone task of an idle agent
            assert used <= capacity[a] + 1e-9 or (len(q) == 1 and idle[a])
        assert all(task_kind[i] == 2 for i in baseline_joint)


def test_pairs_by_hand():
    """Option 3 is the pair (human 0, robot 2): a task it takes goes to both agents' queues and uses both
    agents' capacity."""
    durations = [*DURATIONS, [4.0, 30.0, INF]]  # the pair: task 0 in 4 s, task 1 in 30 s
    joint: dict[int, tuple[int, int]] = {}
    queues = fastest_assign([0, 1, 2], durations, [15.0, 15.0, 30.0], pairs=[(0, 2)], joint=joint)
    # task 0: the pair (4 s < 6 s); task 1: human 0 (8 s, 11 s left); task 2: the robot (5 s, 26 s left)
    assert queues == {0: [0, 1], 1: [], 2: [0, 2]} and joint == {0: (0, 2)}
    # The pair fits only within both agents' capacity left: with the robot at 3 s, task 0 goes to human 0
    # (10 s), task 1 to human 1 (9 s), and task 2 (5 s) fits nobody.
    joint = {}
    assert (
        fastest_assign([0, 1, 2], durations, [15.0, 15.0, 3.0], pairs=[(0, 2)], joint=joint) == {0: [0], 1: [1], 2: []}
        and joint == {}
    )
    # A task too long for everyone goes, alone, to an idle option given nothing yet: a pair when both of its
    # agents are (human 0 alone: 20 s, the pair: 16 s, against capacities of 15 and 3 s).
    joint = {}
    long = [[20.0], [INF], [INF], [16.0]]
    assert fastest_assign([0], long, [15.0, 15.0, 3.0], [True, True, True], pairs=[(0, 2)], joint=joint) == {
        0: [0],
        1: [],
        2: [0],
    } and joint == {0: (0, 2)}
    assert fastest_assign([0], long, [15.0, 15.0, 3.0], [True, True, False], pairs=[(0, 2)]) == {0: [0], 1: [], 2: []}
    # The baseline's kind 2 (joint) goes to a pair, kinds 0 and 1 as before (task 1 to the human with the most
    # capacity left: human 1, 15 s against human 0's 11 s after the joint task).
    joint = {}
    assert baseline_assign([2, 0, 1], [0, 1, 2], durations, KINDS, [15.0, 15.0, 30.0], pairs=[(0, 2)], joint=joint) == {
        0: [0],
        1: [1],
        2: [0, 2],
    } and joint == {0: (0, 2)}
    # Without a pair the joint task waits.
    assert baseline_assign([2, 0, 1], [0, 1, 2], DURATIONS, KINDS, [15.0, 15.0, 30.0]) == {0: [1], 1: [], 2: [2]}
