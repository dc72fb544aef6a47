"""The workflow: takt releases, stage precedence, the WIP cap, durations, and task conservation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig

CONFIG = WorkflowConfig.from_scenario(load_scenario())


@pytest.fixture
def config():
    return CONFIG


def test_products_arrive_at_the_takt(config):
    wf = Workflow(config, np.random.default_rng(0))
    wf.release_due(0.0)
    assert wf.products_released == 1
    wf.release_due(config.takt_s - 0.05)
    assert wf.products_released == 1
    wf.release_due(config.takt_s)
    assert wf.products_released == 2


def test_only_the_first_stage_is_ready_and_stages_unlock_in_order(config):
    wf = Workflow(config, np.random.default_rng(0))
    ready = wf.release_due(0.0)
    first = min(t.stage for t in config.tasks.values())
    assert {wf.tasks[i].stage for i in ready} == {first}
    # Finish everything in order; every promotion respects the stages.
    t = 0.0
    while wf.pending():
        for i in wf.pending():
            later_done = [
                x
                for x in wf.tasks
                if x.product == wf.tasks[i].product and x.stage < wf.tasks[i].stage and x.state != State.DONE
            ]
            assert not later_done
            wf.start(i, "human0", t)
            wf.finish(i, t + 1)
        t += 1
    assert wf.products_done == 1
    assert wf.counts()[State.DONE] == len(config.tasks)


def test_wip_cap_holds_products_at_the_door(config):
    wf = Workflow(config, np.random.default_rng(0))
    wf.release_due(config.takt_s * 20)
    assert wf.products_released == config.max_products_in_flow


def test_durations_have_the_configured_spread(config):
    wf = Workflow(config, np.random.default_rng(3))
    for _ in range(400):
        wf._release_product(0.0)
    packaging = np.array([t.human_s for t in wf.tasks if t.type == "packaging"])
    mean = config.tasks["packaging"].human_s
    assert abs(packaging.mean() - mean) < 0.05 * mean
    assert abs(packaging.std() / mean - config.duration_sd_fraction) < 0.03
    assert packaging.min() >= 0.2 * mean


def test_fatigue_slows_and_skill_speeds_the_human(config):
    base = config.human_duration(10.0, 0.0, 0)
    assert base == 10.0
    assert config.human_duration(10.0, 0.4, 0) == pytest.approx(10.0 * (1 + config.fatigue_slowdown * 0.4))
    assert config.human_duration(10.0, 0.0, 2) == pytest.approx(10.0 * (1 - config.skill_speedup))


def test_start_and_finish_reject_wrong_states(config):
    wf = Workflow(config, np.random.default_rng(0))
    (i,) = wf.release_due(0.0)[:1]
    with pytest.raises(RuntimeError, match="finished while READY"):
        wf.finish(i, 1.0)
    wf.start(i, "robot0", 0.0)
    with pytest.raises(RuntimeError, match="started by human0 while RUNNING"):
        wf.start(i, "human0", 0.0)


def test_bad_task_type_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[workflow.tasks.fasten]\nbaseline = "human"\n')
    with pytest.raises(ScenarioError, match=r"workflow\.tasks\.fasten\.baseline: 'human' may not do this task"):
        WorkflowConfig.from_scenario(load_scenario(path))


def test_a_scenario_may_add_a_task_type(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        '[workflow.tasks.labelling]\nstage = 5\nhuman_station = "packaging"\nrobot_station = ""\n'
        'baseline = "human"\nhuman_s = 3.0\nrobot_s = 0.0\nloads = { grip = [0.1, 0.1, 0.1] }\n'
    )
    config = WorkflowConfig.from_scenario(load_scenario(path))
    assert "labelling" in config.type_names


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.booleans()), min_size=1, max_size=200), st.integers(0, 2**16))
def test_conservation_under_random_schedules(ops, seed):
    """Whatever is started or finished, every released task is in exactly one state and none is lost."""
    config = CONFIG
    wf = Workflow(config, np.random.default_rng(seed))
    running: list[int] = []
    t = 0.0
    for pick, finish in ops:
        t += 1.0
        wf.release_due(t)
        pending = wf.pending()
        if finish and running:
            wf.finish(running.pop(pick % len(running)), t)
        elif pending:
            i = pending[pick % len(pending)]
            wf.start(i, "a", t)
            running.append(i)
        counts = wf.counts()
        assert sum(counts.values()) == len(wf.tasks) == wf.products_released * len(config.tasks)
        assert counts[State.RUNNING] == len(running)
        done_products = {
            p for p in range(wf.products_released) if all(x.state == State.DONE for x in wf.tasks if x.product == p)
        }
        assert len(done_products) == wf.products_done
