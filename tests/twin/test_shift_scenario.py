"""The shift scenario's parts: Poisson arrivals per station, per-human load and time factors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.workflow import Workflow, WorkflowConfig

SHIFT = load_scenario("shift")


def arrivals(demand: float, hours: float, seed: int = 0) -> dict[str, int]:
    # Nobody works here: the work-in-progress cap is lifted so that every arrival enters.
    cfg = WorkflowConfig.from_scenario(
        SHIFT.with_overrides({"workflow.demand": demand, "workflow.max_products_in_flow": 10**6})
    )
    wf = Workflow(cfg, np.random.default_rng(seed))
    counts: dict[str, int] = {}
    for t in range(int(hours * 3600) + 1):  # every second
        for i in wf.release_due(float(t)):
            counts[wf.tasks[i].type] = counts.get(wf.tasks[i].type, 0) + 1
    return counts


@pytest.mark.parametrize("demand", [1.0, 1.5])
def test_each_station_receives_its_poisson_rate(demand):
    hours = 40.0
    counts = arrivals(demand, hours)
    cfg = WorkflowConfig.from_scenario(SHIFT)
    assert set(counts) == set(cfg.arriving) == {f"station_{k}" for k in range(1, 6)}
    for name in cfg.arriving:
        expected = hours * 3600 * demand / cfg.tasks[name].mean_interarrival_s
        assert abs(counts[name] - expected) < 4 * math.sqrt(expected), name  # 4 sigma of a Poisson count


def test_every_arrival_is_a_product_of_one_ready_task():
    cfg = WorkflowConfig.from_scenario(SHIFT)
    wf = Workflow(cfg, np.random.default_rng(1))
    ready = [i for t in range(600) for i in wf.release_due(float(t))]
    assert ready and len({wf.tasks[i].product for i in ready}) == len(ready) == wf.products_released
    assert all(wf.tasks[i].ready_t == wf.tasks[i].released_t for i in ready)
    assert cfg.flow_time_s() == 25.0  # the shortest arriving task (stations 4 and 5, by the operator)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 1000), first=st.integers(1, 3000), span=st.integers(0, 3000))
def test_the_first_release_cycle_is_the_first_cycle_that_releases(seed, first, span):
    cfg = WorkflowConfig.from_scenario(SHIFT)
    wf = Workflow(cfg, np.random.default_rng(seed))
    h, last = 0.1, first + span
    for c in range(first):  # the episode so far
        wf.release_due(c * h)
    got = wf.first_release_cycle(first, last, h)
    probe = Workflow(cfg, np.random.default_rng(seed))
    for c in range(first):
        probe.release_due(c * h)
    expected = next((c for c in range(first, last) if probe._next_due() <= c * h + 1e-9), last)
    assert got == expected


def test_poisson_arrivals_need_an_arriving_type():
    with pytest.raises(ScenarioError, match="mean_interarrival_s > 0"):
        WorkflowConfig.from_scenario(load_scenario().with_overrides({"workflow.arrivals": "poisson"}))


def test_each_human_works_and_strains_by_its_own_factors():
    ep = Episode(SHIFT, EpisodeOptions(method="paper", seed=2, cycles=400, cadence="event", oracle="off"))
    ep.run()
    novice, expert = ep.agents[0], ep.agents[2]
    assert ep.floor.work_s(novice, 10.0, 0.2) == pytest.approx(1.2 / 0.9 * ep.floor.work_s(expert, 10.0, 0.2))
    # The loads the FMUs receive: the task's, times the human's factor (capped at 1).
    from fatigue_auction.twin.fatigue_setup import human_fatigue

    loads = {"shoulder": 0.22, "trunk": 0.9}
    for k, factor in enumerate((1.2, 1.0, 0.85)):
        op = human_fatigue(SHIFT, ["shoulder", "trunk"], 0.2, None, None, False, f"h{k}", load_factor=factor)
        try:
            assert op.project(loads) == {"shoulder": pytest.approx(0.22 * factor), "trunk": min(1.0, 0.9 * factor)}
        finally:
            op.close()
    with pytest.raises(ScenarioError, match="one factor per human"):
        Episode(SHIFT.with_overrides({"human.time_factors": [1.0, 1.0]}), EpisodeOptions(cycles=10))
    from fatigue_auction.twin.scenario_check import check_scenario

    with pytest.raises(ScenarioError, match=r"human\.load_factors: needs one factor per human \(3\)"):
        check_scenario(SHIFT.with_overrides({"human.load_factors": [1.0]}))
