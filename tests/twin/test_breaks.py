"""Rest breaks: the schedule, and episodes in which no human starts work on a break."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.twin.breaks import BreaksConfig
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

SHORT = {"breaks.every_s": 60.0, "breaks.length_s": 20.0, "breaks.first_s": 30.0, "breaks.stagger_s": 10.0}


def test_the_schedule_by_hand():
    b = BreaksConfig(every_s=7200.0, length_s=900.0, first_s=7200.0, stagger_s=300.0)
    assert not b.on_break(0, 7199.9) and b.on_break(0, 7200.0) and b.on_break(0, 8099.9) and not b.on_break(0, 8100.0)
    assert b.on_break(0, 14400.0) and not b.on_break(1, 7200.0) and b.on_break(1, 7500.0)
    assert not BreaksConfig(0.0, 900.0, 0.0, 0.0).on_break(0, 100.0)  # every_s = 0: none


def test_a_bad_schedule_is_refused():
    with pytest.raises(ScenarioError, match="length_s"):
        load_scenario().with_overrides({"breaks.every_s": 600.0, "breaks.length_s": 600.0}).section(
            "breaks", BreaksConfig
        )


@settings(max_examples=200, deadline=None)
@given(
    every=st.sampled_from([0.0, 7.0, 60.0, 0.35]),
    length=st.floats(0.05, 0.9),
    first=st.floats(0.0, 50.0),
    stagger=st.floats(0.0, 5.0),
    human=st.integers(0, 2),
    first_cycle=st.integers(1, 600),
    span=st.integers(0, 400),
    h=st.sampled_from([0.1, 0.05, 1 / 3]),
)
def test_the_first_change_is_the_first_cycle_whose_state_differs(
    every, length, first, stagger, human, first_cycle, span, h
):
    b = BreaksConfig(every, length * every, first, stagger)
    last = first_cycle + span
    before = b.on_break(human, (first_cycle - 1) * h)
    expected = next((c for c in range(first_cycle, last) if b.on_break(human, c * h) != before), last)
    assert b.first_change_cycle(human, first_cycle, last, h) == expected


def test_no_human_starts_work_on_a_break_and_breaks_are_events():
    scenario = load_scenario("cell_2x2").with_overrides(SHORT)
    ep = Episode(scenario, EpisodeOptions(method="paper", seed=1, cycles=3000, cadence="event", oracle="off"))
    log = ep.run()
    tasks = log.task_rows
    human_starts = [
        (int(a[len("human") :]), s)
        for a, s in zip(tasks["agent_id"], tasks["start_t"], strict=True)
        if a.startswith("human")
    ]
    assert len(human_starts) > 20
    assert not [(k, s) for k, s in human_starts if ep.breaks.on_break(k, s)]
    # Every break's start and end is an event: the cycle auctions when there is work pending.
    rounds = set(log.rounds["cycle"])
    boundaries = [
        c
        for c in range(1, 3000)
        if any(ep.breaks.on_break(k, c * ep.h) != ep.breaks.on_break(k, (c - 1) * ep.h) for k in range(2))
    ]
    pending = log.columns["pending"]
    # (a round is logged when it has bids: with every human on break, the pending work may be theirs only)
    everyone_resting = {c for c in boundaries if all(ep.breaks.on_break(k, c * ep.h) for k in range(2))}
    assert all(c in rounds for c in boundaries if pending[c - 1] > 0 and c not in everyone_resting)
    assert len([c for c in boundaries if c not in everyone_resting]) > 10
