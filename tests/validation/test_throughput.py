"""Whole-episode and steady-state throughput against hand-computed answers on synthetic logs, and the
warm-up computed from the scenario."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import WorkflowConfig
from fatigue_auction.validation.analysis.metrics import throughput

H = 0.5  # 20 cycles of 0.5 s: an episode of 10 s whose cycles end at t = 0.5, 1.0, ..., 10.0


def _log(products_at: dict[float, int]) -> dict[str, np.ndarray]:
    t = H * np.arange(1, 21)
    products = np.zeros(20, dtype=np.int64)
    for start, count in products_at.items():
        products[t >= start - 1e-9] = count
    return {"t": t, "products_done": products}


TASKS = {"done_t": [1.0, 3.9, 4.0, 4.5, 7.0, 9.9]}
CYCLES = _log({4.0: 1, 8.0: 2})  # the first product is done in the cycle ending at 4.0, the second at 8.0


def test_whole_and_steady_state_rates_by_hand():
    got = throughput(CYCLES, TASKS, H, warmup_s=4.0)
    # Whole episode: 6 tasks and 2 products in 10 s = 1/360 h.
    assert got["tasks_per_hour"] == pytest.approx(6 * 360)
    assert got["products_per_hour"] == pytest.approx(2 * 360)
    # Steady state: after 4 s, over the remaining 6 s = 1/600 h. The task done at 4.0 and the product counted
    # in the cycle ending at 4.0 belong to the warm-up: 3 tasks (4.5, 7.0, 9.9) and 1 product remain.
    assert (got["tasks_done_steady"], got["products_done_steady"]) == (3, 1)
    assert got["tasks_per_hour_steady"] == pytest.approx(3 * 600)
    assert got["products_per_hour_steady"] == pytest.approx(1 * 600)
    assert got["warmup_s"] == 4.0


def test_no_warm_up_gives_the_whole_episode():
    got = throughput(CYCLES, TASKS, H, warmup_s=0.0)
    assert got["tasks_per_hour_steady"] == got["tasks_per_hour"]
    assert got["products_per_hour_steady"] == got["products_per_hour"]


def test_a_warm_up_longer_than_the_episode_leaves_no_steady_state():
    got = throughput(CYCLES, TASKS, H, warmup_s=10.0)
    assert math.isnan(got["tasks_per_hour_steady"]) and math.isnan(got["products_per_hour_steady"])
    assert got["tasks_per_hour"] == pytest.approx(6 * 360)


def test_auto_warm_up_is_the_first_products_shortest_flow():
    # The study's six stages, each its longest task at the faster eligible agent: material delivery 6 (human),
    # tray loading 6 (robot; pick 4), part transfer 6 (robot; place 4), fasten 8 (hmi 4), inspection 8,
    # packaging 10: 44 s.
    scenario = load_scenario()
    assert WorkflowConfig.from_scenario(scenario).flow_time_s() == pytest.approx(44.0)
    # A slower robot at tray loading makes the human (10 s) the faster agent there: stage 1 takes 10 s.
    slow = scenario.with_overrides({"workflow.tasks.tray_loading.robot_s": 12.0})
    assert WorkflowConfig.from_scenario(slow).flow_time_s() == pytest.approx(48.0)


@pytest.fixture(scope="module")
def short_campaign(tmp_path_factory):
    """A real short campaign of both methods (event cadence, no oracle)."""
    from fatigue_auction.validation.campaign.start import start_campaign

    out = tmp_path_factory.mktemp("short") / "out"
    result = start_campaign(
        load_scenario(),
        ["baseline", "paper"],
        2,
        3,
        out,
        {"cycles": 600, "oracle": "off", "cadence": "event"},
        workers=2,
        progress=False,
    )
    assert not result.failed
    return out


def test_active_cycles_per_minute_is_60_f_times_robot_utilisation(short_campaign):
    from fatigue_auction.validation.campaign.results import read_episodes, read_table

    episodes = read_episodes(short_campaign)
    f = 10.0  # the study's frequency (paper.toml)
    np.testing.assert_allclose(
        episodes["active_cycles_per_min"], 60 * f * episodes["robot_utilisation_pct"] / 100, rtol=1e-12
    )
    cycles = read_table(short_campaign, "cycles", columns=["robot_active", "robots_active"])
    for (_, _), group in cycles.groupby(["method", "episode"]):
        minutes = len(group) / f / 60
        assert group["robot_active"].sum() / minutes == pytest.approx(60 * f * group["robots_active"].mean())
    assert (episodes["warmup_s"] == 44.0).all()  # "auto" in the study's scenario


def test_report_gives_one_verdict_for_the_two_claims_and_warns_on_short_episodes(short_campaign):
    from fatigue_auction.validation.analysis import report

    built = report.build_report(short_campaign)
    table_2 = built.section("Table 2: the study's claims")
    verdicts = next(b for b in table_2.blocks if isinstance(b, report.Table) and b.title == "Verdict per claim")
    claims = verdicts.frame["claim"].tolist()
    assert claims[0] == "throughput (active cycles/min) = 60 f × robot utilisation (%)"
    assert not any(c.startswith("robot utilisation") for c in claims) and len(claims) == 3
    texts = [b.text for b in table_2.blocks if isinstance(b, report.Text)]
    assert any("are one measurement" in t for t in texts)
    assert any("warm-up of 44 s" in t for t in texts)
    # 60 s episodes complete at most a product or two: every product rate is flagged, in both versions.
    for metric in ("products_per_hour", "products_per_hour_steady"):
        assert any(t.startswith("Warning: 4 of 4 episodes") and f"`{metric}`" in t for t in texts), metric
    per_method = next(b for b in table_2.blocks if isinstance(b, report.Table) and b.title == "Per method").frame
    assert {
        "throughput: completed products/h, whole episode",
        "throughput: completed products/h, steady state (after the warm-up)",
    } <= set(per_method["metric"])


def test_the_terminal_table_marks_the_rates_the_report_warns_about(short_campaign):
    from fatigue_auction.validation.analysis import report
    from fatigue_auction.validation.campaign.results import read_episodes
    from fatigue_auction.validation.cli.cmd_run import summary_table

    table_2 = report.build_report(short_campaign).section("Table 2: the study's claims")
    warned = [b.text for b in table_2.blocks if isinstance(b, report.Text) and b.text.startswith("Warning:")]
    printed = summary_table(read_episodes(short_campaign))
    # The report's warnings, word for word, under the table; each rate it names marked in the table.
    assert [line.removeprefix("* ") for line in printed.splitlines() if line.startswith("* ")] == warned
    assert len(warned) >= 2  # 60 s episodes: at most a product or two
    marked = [line.split("  ")[0] for line in printed.splitlines() if line.split("  ")[0].endswith(" *")]
    assert "products/h (whole episode) *" in marked and "products/h (steady state) *" in marked
    assert len(marked) == len(warned)
