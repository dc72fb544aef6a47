"""The co-simulation end to end: real FMUs, the PyBullet cell, HiGHS every round, campaigns on disk."""

from __future__ import annotations

import filecmp
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig
from fatigue_auction.validation.campaign.engine import plan_campaign, run_campaign
from fatigue_auction.validation.campaign.episode import episode_config, pseudonym, run_episode
from fatigue_auction.validation.campaign.results import EpisodeSpec, read_episodes, read_failures, read_table
from fatigue_auction.validation.cli.main import main

SCENARIO = load_scenario()
KEY = bytes(range(32))  # a test key: the campaigns here call the episode function directly
# Fatigue must not change the timing of the work, so that an assignment difference can only come from
# a decision: no slow-down of tired humans, no semaphore widening of the robot's slow-down distance.
# A long human horizon keeps capacity from deciding alone who does the shared tasks.
FROZEN = {
    "workflow.fatigue_slowdown": 0.0,
    "safety.orange_widening_m": 0.0,
    "safety.red_widening_m": 0.0,
    "agents.human_horizon_s": 40.0,
}
FRESH, TIRED = 0.05, 0.7


def episode(method: str, cycles: int = 400, seed: int = 3, scenario=SCENARIO, **options):
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, **options))
    return ep, ep.run()


def tree_files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in root.rglob("*.parquet")}


def test_every_released_task_is_accounted_for():
    ep, log = episode("paper", cycles=600)
    counts = ep.workflow.counts()
    done = log.task_rows["task"]
    assert len(done) == len(set(done)) == counts[State.DONE] > 0
    assert sum(counts.values()) == len(ep.workflow.tasks) == ep.workflow.products_released * 9
    assert counts[State.RUNNING] <= len(ep.agents)
    # Each finished task was done by an agent allowed to do it, after it was ready.
    tasks = pd.DataFrame(log.task_rows)
    for _, row in tasks.iterrows():
        tt = ep.workflow_cfg.tasks[row["type"]]
        assert tt.can(row["agent"])
        assert row["ready_t"] <= row["start_t"] < row["done_t"]


def test_conservation_check_stops_an_episode_that_loses_a_task(monkeypatch):
    """The master's own check: a task left running without an agent (here by a fault injected into the
    workflow's first start) stops the episode in that cycle, naming it."""
    start = Workflow.start

    def start_and_lose_another(self, task_id, agent, t):
        task = start(self, task_id, agent, t)
        lost = next(x for x in self.tasks if x.state in (State.WAITING, State.READY))
        lost.state = State.RUNNING  # running, but no agent holds it
        monkeypatch.setattr(Workflow, "start", start)
        return task

    monkeypatch.setattr(Workflow, "start", start_and_lose_another)
    with pytest.raises(RuntimeError, match=r"cycle 0: task conservation broken"):
        episode("paper", cycles=50)


def test_oracle_is_never_below_an_allocator_and_lp_bounds_it():
    _, log = episode("paper", cycles=400)
    r = pd.DataFrame(log.rounds)
    assert len(r) > 50
    checked = r[r["status"] == "optimal"]
    assert len(checked) == len(r)  # every round checked by default
    best = checked[["welfare", "value_paper", "value_los", "value_local_search"]].max(axis=1)
    assert (checked["optimum"] >= best - 1e-9).all()
    assert (checked["lp_bound"] >= checked["optimum"] - 1e-7).all()
    assert np.allclose(checked["welfare"], checked["value_paper"])
    assert ((checked["ratio"] > 0) & (checked["ratio"] <= 1 + 1e-12)).all()


def test_exact_method_allocates_the_optimum():
    _, log = episode("exact", cycles=300)
    r = pd.DataFrame(log.rounds)
    assert len(r) > 0 and (r["ratio"] == 1.0).all()
    assert (r["welfare"] >= r[["value_paper", "value_los", "value_local_search"]].max(axis=1) - 1e-9).all()


def test_lp_greedy_method_allocates_by_its_own_allocator_and_logs_the_same_columns():
    _, log = episode("lp_greedy", cycles=300)
    r = pd.DataFrame(log.rounds)
    assert len(r) > 0 and set(r["allocator"]) == {"lp_greedy"}
    assert ((r["welfare"] <= r["optimum"] + 1e-9) & (r["ratio"] > 0)).all()
    # Not among the logged cross-check values: the rounds table keeps its columns whatever the method.
    assert {"value_paper", "value_los", "value_local_search"} <= set(r.columns)
    assert not [c for c in r.columns if "lp_greedy" in c]


def test_oracle_sampling_and_off():
    _, log = episode("paper", cycles=300, oracle_every=5)
    status = pd.Series(log.rounds["status"])
    assert (status[::5] == "optimal").all() and (status.drop(status.index[::5]) == "unchecked").all()
    _, log = episode("paper", cycles=200, oracle="off")
    assert set(log.rounds["status"]) == {"unchecked"}


def test_cvxpy_oracle_agrees_with_highs():
    _, a = episode("paper", cycles=150, oracle="highs")
    _, b = episode("paper", cycles=150, oracle="cvxpy")
    assert np.allclose(a.rounds["optimum"], b.rounds["optimum"], rtol=0, atol=1e-6)


def test_baseline_ignores_fatigue_while_the_auction_does_not():
    fresh = SCENARIO.with_overrides({**FROZEN, "human.fatigue_start": FRESH})
    tired = SCENARIO.with_overrides({**FROZEN, "human.fatigue_start": TIRED})
    assignments = {}
    for name, scenario in (("fresh", fresh), ("tired", tired)):
        for method in ("baseline", "paper"):
            _, log = episode(method, cycles=1500, scenario=scenario)
            assignments[name, method] = list(zip(log.task_rows["task"], log.task_rows["agent"], strict=True))
    assert assignments["fresh", "baseline"] == assignments["tired", "baseline"]
    assert assignments["fresh", "paper"] != assignments["tired", "paper"]


def human_share(model: str, f0: float) -> float:
    scenario = SCENARIO.with_overrides({**FROZEN, "bids.model": model, "human.fatigue_start": f0})
    _, log = episode("paper", cycles=1500, scenario=scenario)
    agents = log.task_rows["agent"]
    either = [
        a for a, t in zip(agents, log.task_rows["type"], strict=True) if t in ("tray_loading", "pick", "part_transfer")
    ]
    return either.count("human") / len(either)


def test_paper_literal_bids_give_a_more_fatigued_human_more_work():
    """The documented finding: the study's formulas, maximised, reward fatigue with work."""
    assert human_share("paper_literal", TIRED) > human_share("paper_literal", FRESH)
    assert human_share("fatigue_aware", TIRED) < human_share("fatigue_aware", FRESH)


def test_event_cadence_holds_fewer_auctions():
    _, every = episode("paper", cycles=600)
    _, event = episode("paper", cycles=600, cadence="event")
    assert 0 < event.n_rounds < every.n_rounds / 2
    assert len(event.task_rows["task"]) > 0


def test_decisions_are_explained_term_by_term():
    _, log = episode("paper", cycles=300)
    d = pd.DataFrame(log.decision_rows)
    assert len(d) > 0
    fatigue_aware = d["term_value"] - d[
        ["term_time", "term_energy", "term_proximity", "term_fatigue", "term_complexity"]
    ].sum(axis=1)
    assert np.allclose(fatigue_aware, d["bid"])
    assert (d.loc[d["agent"] == "robot0", "term_fatigue"] == 0).all()
    assert (d.loc[d["agent"] == "human0", "term_time"] == 0).all()


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "a"
    specs = plan_campaign(["baseline", "paper"], 2, 7, episode_config(SCENARIO, {"cycles": 250}, KEY))
    result = run_campaign(run_episode, specs, out, workers=2, progress=False)
    assert not result.failed and len(result.done) == 4
    return out, specs


def test_campaign_is_deterministic_and_resumes(campaign, tmp_path):
    out, specs = campaign
    again = tmp_path / "b"
    run_campaign(run_episode, specs, again, workers=1, progress=False)
    a, b = tree_files(out), tree_files(again)
    assert a.keys() == b.keys()
    for name in a:
        if "timings" not in name:
            assert filecmp.cmp(a[name], b[name], shallow=False), name
    # A crash that lost one episode's commit marker: the rerun redoes that episode only, byte for byte.
    summary = next((again / "summaries").rglob("*.json"))
    summary.unlink()
    result = run_campaign(run_episode, specs, again, workers=1, progress=False)
    assert len(result.done) == 1 and len(result.skipped) == 3
    for name in a:
        if "timings" not in name:
            assert filecmp.cmp(a[name], tree_files(again)[name], shallow=False), name


def test_campaign_summary_matches_the_logged_cycles(campaign):
    out, _ = campaign
    episodes = read_episodes(out)
    cycles = read_table(out, "cycles")
    for (method, ep), group in cycles.groupby(["method", "episode"]):
        row = episodes[(episodes["method"] == method) & (episodes["episode"] == ep)].iloc[0]
        assert row["cycles"] == len(group) == 250
        assert row["robot_utilisation_pct"] == pytest.approx(100 * group["robot_active"].mean())
        assert row["mean_fatigue"] == pytest.approx(group["fatigue"].mean())
        assert row["active_cycles_per_min"] == pytest.approx(group["robot_active"].sum() / (250 * 0.1 / 60))
    decisions = read_table(out, "decisions")
    humans = set(decisions.loc[~decisions["agent"].str.startswith("robot"), "agent"])
    assert humans == {pseudonym("human0", KEY)}


def test_broken_fmu_fails_its_episode_alone(tmp_path):
    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    good = episode_config(SCENARIO, {"cycles": 100}, KEY)
    broken = episode_config(SCENARIO, {"cycles": 100, "fatigue_fmu": str(bad), "fmu_map": "load=TL,fatigue=f"}, KEY)
    specs = [EpisodeSpec("paper", 0, 1, good), EpisodeSpec("paper", 1, 2, broken), EpisodeSpec("paper", 2, 3, good)]
    result = run_campaign(run_episode, specs, tmp_path / "out", workers=1, progress=False)
    assert [s.episode for s in result.done] == [0, 2]
    (failure,) = result.failed
    assert failure.episode == 1 and "broken.fmu" in failure.error
    assert len(read_failures(tmp_path / "out")) == 1


def test_privacy_option_drops_raw_fatigue(tmp_path):
    scenario = SCENARIO.with_overrides({"privacy.fatigue_detail": "semaphore"})
    specs = plan_campaign(["paper"], 1, 1, episode_config(scenario, {"cycles": 100}, KEY))
    run_campaign(run_episode, specs, tmp_path, workers=1, progress=False)
    cycles = read_table(tmp_path, "cycles")
    assert "semaphore" in cycles and not any(c.startswith("fatigue") for c in cycles.columns)
    assert np.isfinite(read_episodes(tmp_path)["mean_fatigue"]).all()


def test_run_command_rejects_bad_input_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[bids]\nbundle_sise = 2\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "unknown key 'bids.bundle_sise'" in capsys.readouterr().err
    assert main(["run", "--methods", "paper,greedy", "--out", str(tmp_path / "o")]) == 2
    assert "unknown method 'greedy'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_run_command_hours_ask_for_cycles_at_the_scenarios_frequency(tmp_path, capsys):
    out = tmp_path / "h"
    assert (
        main(
            [
                "run",
                "--episodes",
                "1",
                "--hours",
                "0.005",
                "--methods",
                "paper",
                "--workers",
                "1",
                "--out",
                str(out),
                "--no-progress",
                "--no-report",
                "--oracle",
                "off",
            ]
        )
        == 0
    )
    assert read_episodes(out)["cycles"].tolist() == [180]  # 18 s at 10 Hz
    assert main(["run", "--hours", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--hours: must be > 0, got 0.0" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: the two ways to give the length exclude each other
        main(["run", "--hours", "1", "--cycles", "10", "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()


def test_run_command_end_to_end(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(["run", "--episodes", "1", "--cycles", "120", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    )
    text = capsys.readouterr().out
    assert "throughput (active cycles/min)" in text and "[study 360 ± 5]" in text
    assert (out / "episodes.parquet").exists()
    # The report of a real (small) campaign has every section, figures embedded, a picture per role.
    html = (out / "report.html").read_text()
    for title in (
        "Table 2: the study&#x27;s claims",
        "Statistics",
        "Figures",
        "Optimality gap",
        "Why the winners won",
        "The cell",
        "Run manifest",
    ):
        assert f">{title}</h2>" in html, title
    assert html.count("<img alt='cell_") == 6 and html.count("data:image/png;base64,") >= 13
    # Running it again finds everything done.
    assert (
        main(
            [
                "run",
                "--episodes",
                "1",
                "--cycles",
                "120",
                "--workers",
                "1",
                "--out",
                str(out),
                "--no-progress",
                "--no-report",
            ]
        )
        == 0
    )
    assert "0 episodes run, 2 already done" in capsys.readouterr().out
    shutil.rmtree(out)


@pytest.mark.slow
def test_dask_cluster_writes_the_same_files_as_the_process_pool(campaign, tmp_path):
    """The `--scheduler` path on a local Dask cluster: the same episodes, byte for byte."""
    distributed = pytest.importorskip("distributed")
    out, specs = campaign
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
    ) as cluster:
        result = run_campaign(
            run_episode, specs, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert not result.failed
    a, b = tree_files(out), tree_files(tmp_path / "dask")
    assert a.keys() == b.keys()
    for name in a:
        if "timings" not in name:
            assert filecmp.cmp(a[name], b[name], shallow=False), name


def test_isolated_fmu_gives_the_same_episode():
    _, inline = episode("paper", cycles=120)
    _, isolated = episode("paper", cycles=120, isolate_fmu=True)
    assert np.array_equal(inline.columns["fatigue"], isolated.columns["fatigue"])
    assert inline.task_rows == isolated.task_rows


def test_two_humans_and_two_robots_share_the_work():
    """N humans and M robots from the scenario: each human has its own FMUs, every agent gets work,
    the oracle still bounds the allocation, and the conservation check holds every cycle."""
    scenario = SCENARIO.with_overrides(
        {
            "agents.humans": 2,
            "agents.robots": 2,
            "workflow.takt_s": 15.0,
            "cell.robot_bases": [[0.0, 0.0, 0.75], [1.0, 0.0, 0.75]],
            "cell.human_starts": ["hmi_supervision", "packaging"],
        }
    )
    ep, log = episode("paper", cycles=900, scenario=scenario)
    assert [a.id for a in ep.agents] == ["human0", "human1", "robot0", "robot1"]
    done = pd.DataFrame(log.task_rows)
    assert {"human0", "human1", "robot0"} <= set(done["agent_id"])
    assert set(done.loc[done["agent_id"] == "robot1", "type"]) <= {"pick"}
    r = pd.DataFrame(log.rounds)
    assert (r["capacities"].map(len) == 4).all()
    robot1_bids = {
        ep.workflow.tasks[row["task_ids"][p]].type
        for _, row in r.iterrows()
        for j, a in enumerate(row["bid_agent"])
        if a == 3
        for p in row["bid_tasks"][row["bid_ptr"][j] : row["bid_ptr"][j + 1]]
    }
    assert robot1_bids == {"pick"}
    checked = r[r["status"] == "optimal"]
    assert len(checked) == len(r) and (checked["optimum"] >= checked["welfare"] - 1e-9).all()
    assert log.columns["humans_working"].max() == 2


@pytest.mark.parametrize("method", ["paper", "baseline"])
def test_a_task_longer_than_the_horizon_is_still_done(method):
    """With a human horizon shorter than every human task, the human-only first stage (material delivery)
    is still done: an idle agent may take one task longer than its horizon, alone."""
    scenario = SCENARIO.with_overrides({"agents.human_horizon_s": 3.0})
    _, log = episode(method, cycles=1200, scenario=scenario, cadence="event", oracle="off")
    tasks = pd.DataFrame(log.task_rows)
    delivered = tasks[tasks["type"] == "material_delivery"]
    assert len(delivered) >= 2 and (delivered["agent"] == "human").all()
    human = tasks[tasks["agent"] == "human"].sort_values("start_t")
    assert (human["start_t"].to_numpy()[1:] >= human["done_t"].to_numpy()[:-1]).all()


def test_an_idle_human_steps_out_of_a_robots_way():
    """The human starts idle at the only station where there is work, a robot-only task whose pose the
    station interlock keeps clear of the human: the human walks aside and the robot does the task."""
    scenario = SCENARIO.with_overrides(
        {
            "cell.human_starts": ["tray_loading"],
            "workflow.tasks.material_delivery.human_station": "",
            "workflow.tasks.material_delivery.robot_station": "tray_loading",
            "workflow.tasks.material_delivery.robot_s": 4.0,
            "workflow.tasks.material_delivery.baseline": "robot",
        }
    )
    _, log = episode("paper", cycles=300, scenario=scenario, cadence="event", oracle="off")
    tasks = pd.DataFrame(log.task_rows)
    first = tasks[tasks["type"] == "material_delivery"].iloc[0]
    assert first["agent"] == "robot" and first["start_t"] < 5.0 and first["done_t"] < 20.0


def test_an_idle_human_does_not_hold_a_travelling_robot_for_good():
    """In this 2x2 episode both humans used to end up idle at part_transfer, next to robot 0's way from home to
    place: the separation monitor held the robot still there, with the work queued behind it, and without the
    step-aside rule (its delay set out of reach) no task was done after 548 s. Since the interlock reads where
    each arm is and a station holds one operator, they no longer end up there together: the cell works on to
    the end of the episode with the rule and without it (seeds 0-6 alike, when this changed)."""

    def last_done(after_s: float) -> tuple[float, int]:
        scenario = load_scenario("cell_2x2").with_overrides({"agents.step_aside_after_s": after_s})
        _, log = episode("paper", cycles=9000, seed=2, scenario=scenario, cadence="event", oracle="off")
        done = log.task_rows["done_t"]
        return max(done), len(done)

    held, n_held = last_done(1e9)
    cleared, n_cleared = last_done(5.0)
    assert held > 890.0 and cleared > 890.0
    assert min(n_held, n_cleared) > 200


def test_the_threshold_rule_gives_a_tired_human_no_work_and_fastest_the_quicker_agent():
    tired = SCENARIO.with_overrides({"human.fatigue_start": 0.3})  # above the green band (0.25) from the start
    _, log = episode("threshold", cycles=1500, scenario=tired, cadence="event", oracle="off")
    done = pd.DataFrame(log.task_rows)
    robot_can = {name for name, t in WorkflowConfig.from_scenario(SCENARIO).tasks.items() if t.robot_station}
    assert len(done) > 10 and set(done.loc[done["agent"] == "human", "type"]).isdisjoint(robot_can)
    _, fresh = episode("threshold", cycles=1500, cadence="event", oracle="off")
    assert "human" in set(fresh.task_rows["agent"])
    _, fast = episode("fastest", cycles=1500, cadence="event", oracle="off")
    assert len(fast.task_rows["task"]) > 20 and not fast.rounds["cycle"]  # a rule: no auction rounds
