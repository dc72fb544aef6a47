"""The sensitivity analysis re-runs the real co-simulation per setting: campaigns, summary, report, CLI."""

from __future__ import annotations

import math
from contextlib import nullcontext

import numpy as np
import pandas as pd
import pytest

from fatigue_auction.validation.analysis.report import Image, Table
from fatigue_auction.validation.analysis.sensitivity import (
    COLUMNS,
    METRICS,
    check_claim,
    relative_changes,
    sensitivity_section,
    write_sensitivity_report,
)
from fatigue_auction.validation.campaign.results import read_episodes, read_table
from fatigue_auction.validation.campaign.sensitivity import (
    SensitivityError,
    default_values,
    parse_values,
    plan_settings,
    run_sensitivity,
)
from fatigue_auction.validation.cli.main import main

CYCLES = 150


@pytest.fixture(scope="module")
def fatigue_run(tmp_path_factory, paper):
    out = tmp_path_factory.mktemp("sens") / "fatigue"
    result = run_sensitivity(
        paper,
        "fatigue_rate",
        [1.0, 1.5],
        runs=1,
        cycles=CYCLES,
        methods=["paper"],
        out=out,
        workers=2,
        oracle="off",
        progress=False,
    )
    return result


@pytest.fixture(scope="module")
def frequency_run(tmp_path_factory, paper):
    out = tmp_path_factory.mktemp("sens") / "frequency"
    return run_sensitivity(
        paper,
        "frequency",
        [5.0, 10.0],
        runs=1,
        cycles=CYCLES,
        methods=["baseline", "paper"],
        out=out,
        workers=2,
        oracle="off",
        progress=False,
    )


def test_defaults_are_nominal_and_ten_percent(paper):
    assert default_values(paper, "w1") == [0.54, 0.6, 0.66]
    assert default_values(paper, "w3") == [0.45, 0.5, 0.55]
    assert default_values(paper, "fatigue_rate") == [0.9, 1.0, 1.1]
    assert default_values(paper, "frequency") == [5.0, 10.0, 20.0]
    # equal simulated time: 2500 cycles at 10 Hz are 1250 at 5 Hz and 5000 at 20 Hz
    assert [s.cycles for s in plan_settings(paper, "frequency")] == [1250, 2500, 5000]
    assert [s.cycles for s in plan_settings(paper, "w2", cycles=300)] == [300, 300, 300]
    assert [s.name for s in plan_settings(paper, "w1")] == ["w1=0.54", "w1=0.6", "w1=0.66"]


def test_each_setting_is_a_campaign_and_the_summary_has_a_row_per_setting_method_metric(frequency_run):
    out = frequency_run.out
    for name in ("frequency=5", "frequency=10"):
        episodes = read_episodes(out / name)
        assert sorted(episodes["method"]) == ["baseline", "paper"]
        assert (out / name / "manifest.json").exists()
    summary = pd.read_parquet(out / "sensitivity.parquet")
    assert list(summary.columns) == COLUMNS
    assert len(summary) == 2 * 2 * len(METRICS)
    assert set(summary["metric"]) == {m for m, _ in METRICS}
    assert set(summary["param"]) == {"frequency"} and set(summary["value"]) == {5.0, 10.0}
    assert (summary["n"] == 1).all()
    # the summary's mean is the campaign's own value
    ep = read_episodes(out / "frequency=5")
    row = summary[(summary["value"] == 5.0) & (summary["method"] == "paper") & (summary["metric"] == "mean_fatigue")]
    assert row["mean"].item() == ep.loc[ep["method"] == "paper", "mean_fatigue"].item()


def test_frequency_changes_the_communication_step_at_equal_duration(frequency_run):
    out = frequency_run.out
    for f, cycles in ((5.0, CYCLES // 2), (10.0, CYCLES)):
        table = read_table(out / f"frequency={f:g}", "cycles", columns=["cycle", "t"])
        mine = table[table["method"] == "paper"].sort_values("cycle")
        assert len(mine) == cycles
        assert np.allclose(np.diff(mine["t"].to_numpy()), 1.0 / f)
        assert mine["t"].max() == pytest.approx(CYCLES / 10.0)  # the same 15 s simulated


def test_higher_fatigue_rate_means_more_fatigue_in_the_same_episode(fatigue_run):
    out = fatigue_run.out
    nominal, faster = (read_episodes(out / name) for name in ("fatigue_rate=1", "fatigue_rate=1.5"))
    assert nominal["seed"].item() == faster["seed"].item()
    f0 = 0.2
    # the FMUs' rate really changed: the fatigue gained above f0 grows with the rate (not exactly 1.5x: the
    # human's work and the 3CC-r dynamics are not linear in the rate)
    gain_nominal = nominal["mean_fatigue"].item() - f0
    gain_faster = faster["mean_fatigue"].item() - f0
    assert gain_nominal > 0
    assert gain_faster > 1.2 * gain_nominal
    cycles = {
        name: read_table(out / name, "cycles", columns=["cycle", "fatigue"]).sort_values("cycle")
        for name in ("fatigue_rate=1", "fatigue_rate=1.5")
    }
    assert cycles["fatigue_rate=1.5"]["fatigue"].iloc[-1] > cycles["fatigue_rate=1"]["fatigue"].iloc[-1]


def test_report_has_a_section_per_metric_with_curve_table_and_claim(fatigue_run):
    written = write_sensitivity_report(fatigue_run.out, markdown=True)
    assert [p.name for p in written] == ["sensitivity.html", "sensitivity.md"]
    html = written[0].read_text()
    md = written[1].read_text()
    for _, label in METRICS:
        assert f"## {label}" in md
        assert label in html
    assert md.count("![sensitivity_fatigue_rate_") == len(METRICS)
    assert "data:image/png;base64," in html
    assert "claim" in md
    section = sensitivity_section(fatigue_run.out)
    assert sum(isinstance(b, Image) for b in section.blocks) == len(METRICS)
    assert sum(isinstance(b, Table) for b in section.blocks) == len(METRICS)


def test_relative_change_and_claim_on_a_hand_made_summary():
    frame = pd.DataFrame(
        {
            "param": "w1",
            "value": [0.54, 0.6, 0.66, 0.54, 0.6, 0.66],
            "method": "paper",
            "metric": ["a", "a", "a", "b", "b", "b"],
            "mean": [98.0, 100.0, 102.5, 1.0, 1.0, 1.05],
            "sd": 1.0,
            "n": 5,
        }
    )
    changes = relative_changes(frame, 0.6)
    a = changes[changes["metric"] == "a"]
    assert a["change_pct"].tolist() == pytest.approx([-2.0, 0.0, 2.5])
    assert a["param_change_pct"].tolist() == pytest.approx([-10.0, 0.0, 10.0])
    assert a["at_step"].tolist() == [True, False, True]
    ca, cb = check_claim(changes, "a"), check_claim(changes, "b")
    assert ca.holds and ca.worst_pct == pytest.approx(2.5) and "0.66" in ca.worst
    assert not cb.holds and cb.worst_pct == pytest.approx(5.0)
    assert "does not hold" in cb.sentence()
    # no nominal setting: nothing to compare with
    untested = check_claim(relative_changes(frame[frame["value"] != 0.6], 0.6), "a")
    assert not untested.tested and math.isnan(untested.worst_pct)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--param", "w5"], "invalid choice: 'w5'"),
        (["--param", "w1", "--values", "0.5,abc"], "'abc' is not a number"),
        (["--param", "w1", "--values", ""], "at least one number"),
        (["--param", "w1", "--values", "0.5,0.5"], "listed twice"),
        (["--param", "w1", "--values=-0.1,0.6"], "auction.w1"),
        (["--param", "fatigue_rate", "--values", "0,1"], "fatigue_rate 0 must be > 0"),
        (["--param", "frequency", "--values", "0,10"], "frequency 0 Hz must be > 0"),
        (["--param", "w1", "--runs", "0"], "--runs: must be >= 1"),
        (["--param", "w1", "--methods", "paper,nope"], "unknown method 'nope'"),
    ],
)
def test_bad_input_is_rejected_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) if message.startswith("invalid choice") else nullcontext():
        code = main(["sensitivity", *argv, "--out", str(out), "--cycles", "10", "--no-progress"])
        assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_parse_values():
    assert parse_values("0.54, 0.6,0.66") == [0.54, 0.6, 0.66]
    with pytest.raises(SensitivityError, match="not a finite number"):
        parse_values("1,inf")


def test_rate_scale_is_checked_and_a_third_party_fmu_is_warned(paper):
    from fatigue_auction.twin.fatigue_setup import rate_scale
    from fatigue_auction.twin.scenario import ScenarioError

    assert rate_scale(paper) == 1.0
    assert rate_scale(paper.with_overrides({"fatigue.rate_scale": 1.2})) == 1.2
    with pytest.raises(ScenarioError, match=r"fatigue\.rate_scale: must be > 0"):
        rate_scale(paper.with_overrides({"fatigue.rate_scale": 0.0}))
    with pytest.warns(UserWarning, match="rate_scale = 1.2 is ignored.*other.fmu"):
        rate_scale(paper.with_overrides({"fatigue.rate_scale": 1.2}), "/x/other.fmu")
