"""The auction's window (twin/round_window.py): the oldest ready tasks enter a round, the rest wait; checked
in the scenario with an error naming the key; off by default, on in a shift episode (rounds bounded, the
oldest tasks priced, the two engines alike)."""

from types import SimpleNamespace

import pytest

from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.round_window import RoundWindow, WindowConfig, auction_section
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.scenario_check import check_scenario


def workflow(ready: list[float], types: str = "") -> SimpleNamespace:
    """A stand-in for the workflow: what the window reads (the tasks' ready times and types, the revision, the
    types' stations: type "a" at the human station "x", "b" at "y", "c" a robot's only, at "z")."""
    stations = {"a": ("x", "p"), "b": ("y", "q"), "c": ("", "z")}
    config = SimpleNamespace(
        tasks={k: SimpleNamespace(human_station=h, robot_station=r) for k, (h, r) in stations.items()}
    )
    types = types or "a" * len(ready)
    return SimpleNamespace(
        tasks=[SimpleNamespace(ready_t=t, type=k) for t, k in zip(ready, types, strict=True)],
        revision=0,
        config=config,
    )


def test_off_by_default_and_every_task_enters():
    weights, config = auction_section(load_scenario())
    assert config.window == 0 and weights.w1 == 0.6
    assert load_scenario("shift").data["auction"]["window"] == 0
    w = RoundWindow(config, workflow([3.0, 1.0, 2.0]))
    assert w.tasks([0, 1, 2]) == [0, 1, 2]
    assert not w.due()


def test_the_oldest_enter_in_their_given_order():
    # Ready at 5, 1, 3, 1, 4: the three oldest are 1 and 3 (both ready at 1; ties by release order) and 2.
    w = RoundWindow(WindowConfig(3), workflow([5.0, 1.0, 3.0, 1.0, 4.0]))
    assert w.tasks([0, 1, 2, 3, 4]) == [1, 2, 3]
    assert w.tasks([4, 3, 2, 1, 0]) == [3, 2, 1]  # the caller's order kept
    assert w.tasks([0, 4]) == [0, 4]  # no more than the window: all of them


def test_per_station_the_oldest_of_each_station_enter():
    # Stations x, x, y, x, z, y ready at 1..6: two of each station enter, the third of x (ready at 4) waits.
    flow = workflow([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "aabacb")
    w = RoundWindow(WindowConfig(2, "station"), flow)
    assert w.tasks([0, 1, 2, 3, 4, 5]) == [0, 1, 2, 4, 5]
    flow.revision += 1
    assert w.due()
    # Every station within its bound: all enter and nothing is held back, though more than 2 in all.
    assert w.tasks([1, 2, 4]) == [1, 2, 4]
    flow.revision += 1
    assert not w.due()


def test_a_round_is_due_when_a_task_changes_state_while_some_wait():
    flow = workflow([1.0, 2.0, 3.0])
    w = RoundWindow(WindowConfig(2), flow)
    w.tasks([0, 1, 2])
    assert not w.due()  # nothing changed since the round
    flow.revision += 1  # a task started: its place goes to the oldest of the rest
    assert w.due()
    w.tasks([1, 2])  # that round holds nothing back
    flow.revision += 1
    assert not w.due()


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("window", -1, "must be an integer >= 0"),
        ("window", 2.5, "must be an integer"),
        ("window_scope", "product", "must be one of 'cell', 'station'"),
    ],
)
def test_a_bad_window_is_named(key, value, needle):
    scenario = load_scenario("shift").with_overrides({f"auction.{key}": value})
    with pytest.raises(ScenarioError, match=rf"auction\.{key}: " + needle):
        check_scenario(scenario)


def test_the_weights_are_still_checked():
    with pytest.raises(ScenarioError, match=r"auction\.w2: must be finite and >= 0"):
        auction_section(load_scenario().with_overrides({"auction.w2": -1.0}))


def run(window: int, engine: str, cycles: int = 3000) -> Episode:
    scenario = load_scenario("shift").with_overrides({"workflow.demand": 1.5, "auction.window": window})
    ep = Episode(scenario, EpisodeOptions(method="paper", seed=3, cycles=cycles, oracle="off", engine=engine))
    ep.run()
    return ep


def test_a_shift_episode_prices_only_the_oldest_tasks():
    """At 1.5x demand the queue outgrows a window of 4: no round prices more than 4 tasks, and a round's
    tasks are the oldest ready ones (the log's rounds hold their task ids; a task's ready time is fixed)."""
    ep = run(4, "event")
    rounds, tasks = ep.log.rounds, ep.workflow.tasks
    sizes = rounds["n_tasks"]
    assert max(sizes) == 4
    assert sum(s == 4 for s in sizes) > 10  # the window bound many rounds (the check below is not empty)
    for cycle, ids in zip(rounds["cycle"], rounds["task_ids"], strict=True):
        t = cycle * ep.h
        newest = max((tasks[i].ready_t, i) for i in ids)
        # Every task that waited at the round (ready by then, not started before it) and is older than the
        # newest one priced was priced too. (A task started at t was still waiting: dispatch follows the round.)
        older = {
            task.id
            for task in tasks
            if task.ready_t <= t + 1e-9 and not task.start_t < t and (task.ready_t, task.id) < newest
        }
        assert older <= set(ids), (cycle, sorted(older - set(ids)))


def test_the_window_keeps_the_two_engines_alike():
    """The window's own rounds (a task started while others wait) are due in both engines alike: the event
    engine never crosses one in a still span."""
    event, step = run(4, "event", 1500), run(4, "step", 1500)
    for column in ("cycle", "task_ids", "n_bids", "welfare"):
        assert event.log.rounds[column] == step.log.rounds[column], column
    assert event.cycles_spanned > 0
