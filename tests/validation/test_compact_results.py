"""Compact results (``--results compact``): the same summaries as full results of the same episodes, a trace that
is the binned maximum of the full cycles, resume, the reports, and one form per directory."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.analysis.experiment_report import build_experiment_report
from fatigue_auction.validation.analysis.report import Image, Text, build_report
from fatigue_auction.validation.campaign.compact import INSTANCE_COLUMNS, trace_columns, trace_every
from fatigue_auction.validation.campaign.experiment import ExperimentError, load_design, run_experiment
from fatigue_auction.validation.campaign.results import (
    ResultsError,
    is_wall_clock,
    list_tables,
    read_episodes,
    read_manifest,
    read_table,
    table_path,
)
from fatigue_auction.validation.campaign.start import start_campaign

# Whole campaigns: with the slow tests (CI runs them), to keep the default run short.
pytestmark = pytest.mark.slow

# The shift cell (three humans: one fatigue column each), 45 s: four full 10 s trace bins and a half one.
CYCLES = 450
OPTIONS = {"cycles": CYCLES, "oracle": "highs", "cadence": "event"}
METHODS = ["paper"]


def _campaign(out: Path, results: str, episodes: int = 1):
    result = start_campaign(
        load_scenario("shift"), METHODS, episodes, 3, out, OPTIONS, workers=1, progress=False, results=results
    )
    assert not result.failed, result.failed
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("compact")
    _campaign(base / "full", "full")
    _campaign(base / "compact", "compact")
    return base / "full", base / "compact"


def test_trace_is_the_maximum_over_each_bin_at_its_first_cycle():
    cycles = {
        "cycle": np.arange(5, dtype=np.int32),
        "t": np.array([0.1, 0.2, 0.3, 0.4, 0.5]),
        "fatigue": np.array([0.1, 0.3, 0.2, 0.2, 0.5]),
        "semaphore": np.array([0, 1, 0, 0, 2], dtype=np.int8),
        "pending": np.array([1, 2, 3, 4, 5]),  # not a traced column
    }
    trace = trace_columns(cycles, h=5.0)  # 10 s / 5 s: bins of two cycles, the last of one
    assert trace_every(5.0) == 2 and set(trace) == {"cycle", "t", "fatigue", "semaphore"}
    assert trace["cycle"].tolist() == [0, 2, 4] and trace["t"].tolist() == [0.1, 0.3, 0.5]
    assert trace["fatigue"].tolist() == [0.3, 0.2, 0.5] and trace["semaphore"].tolist() == [1, 0, 2]


def test_compact_summaries_equal_full_summaries_of_the_same_episodes(runs):
    full, compact = runs
    pd.testing.assert_frame_equal(read_episodes(full), read_episodes(compact))
    assert read_manifest(compact)["results"] == "compact" and "results" not in read_manifest(full)


def test_compact_writes_the_trace_and_reduced_rounds_instead_of_the_per_cycle_tables(runs):
    full, compact = runs
    assert {"cycles", "timings", "decisions", "trace"} - set(list_tables(compact)) == {"cycles", "timings", "decisions"}
    assert "trace" not in list_tables(full)
    # The trace from the full cycles file by another path: pandas' group maximum over 100-cycle bins.
    cycles = read_table(full, "cycles")
    humans = [c for c in cycles.columns if c.endswith("_fatigue")]
    assert len(humans) == 3
    every = trace_every(0.1)
    expected = cycles.groupby(cycles["cycle"] // every)[["fatigue", "semaphore", *humans]].max().reset_index(drop=True)
    trace = read_table(compact, "trace")
    assert len(trace) == -(-CYCLES // every) == 5
    assert trace["cycle"].tolist() == cycles["cycle"].iloc[::every].tolist()
    assert np.array_equal(trace["t"], cycles["t"].iloc[::every])
    for column in ("fatigue", "semaphore", *humans):
        assert np.array_equal(trace[column].to_numpy(), expected[column].to_numpy()), column
    # The rounds keep every statistic, not the instance; their values are the full rounds'.
    full_rounds, compact_rounds = read_table(full, "rounds"), read_table(compact, "rounds")
    assert len(compact_rounds) > 0
    assert set(full_rounds.columns) - set(compact_rounds.columns) == set(INSTANCE_COLUMNS)
    pd.testing.assert_frame_equal(compact_rounds, full_rounds[list(compact_rounds.columns)])
    for name in ("tasks", "proposals"):
        pd.testing.assert_frame_equal(read_table(full, name), read_table(compact, name))


def test_full_results_are_unchanged_by_the_option(runs, tmp_path):
    """The default form writes the very bytes an explicit 'full' does (and every table of the log)."""
    full, _ = runs
    again = tmp_path / "again"
    start_campaign(load_scenario("shift"), METHODS, 1, 3, again, OPTIONS, workers=1, progress=False)
    for name in list_tables(full):
        if not is_wall_clock(name):
            a, b = table_path(full, name, ("paper", 0)), table_path(again, name, ("paper", 0))
            assert a.read_bytes() == b.read_bytes(), name


def test_a_compact_campaign_resumes_and_extends(tmp_path):
    out = tmp_path / "resumed"
    first = _campaign(out, "compact", episodes=1)
    written = table_path(out, "trace", ("paper", 0)).read_bytes()
    second = _campaign(out, "compact", episodes=2)
    assert [s.key for s in first.done] == [("paper", 0)]
    assert [s.key for s in second.skipped] == [("paper", 0)] and [s.key for s in second.done] == [("paper", 1)]
    assert table_path(out, "trace", ("paper", 0)).read_bytes() == written
    assert read_episodes(out)["episode"].tolist() == [0, 1]
    assert not (out / "cycles").exists()


def test_one_directory_holds_one_form(runs, tmp_path, cli):
    full, compact = runs
    with pytest.raises(ResultsError, match=r"results here are in the 'compact' form and this run writes the 'full'"):
        _campaign(compact, "full")
    with pytest.raises(ResultsError, match=r"'full' form and this run writes the 'compact' form"):
        _campaign(full, "compact")
    code, _, err = cli(
        "run",
        "shift",
        "--cycles",
        CYCLES,
        "--cadence",
        "event",
        "--methods",
        "paper",
        "--seed",
        3,
        "--episodes",
        1,
        "--out",
        compact,
        "--no-progress",
        "--no-report",
    )
    assert code != 0 and "'compact' form" in err and "--results compact" in err
    assert read_episodes(compact)["episode"].tolist() == [0]  # nothing was written


def test_the_report_of_compact_results_says_what_it_leaves_out(runs):
    full, compact = runs
    rep, ref = build_report(compact), build_report(full)
    figures = rep.section("Figures")
    texts = [b.text for b in figures.blocks if isinstance(b, Text)]
    assert any(t.startswith("Compact results (`--results compact`) keep no per-cycle table") for t in texts)
    assert not any(isinstance(b, Image) and b.name == "fatigue_over_cycles" for b in figures.blocks)
    assert any(isinstance(b, Image) and b.name == "fatigue_over_cycles" for b in ref.section("Figures").blocks)
    # Every other section is there, from the summaries and the rounds both forms hold.
    assert [s.title for s in rep.sections] == [s.title for s in ref.sections]
    worst = [b.text for s in rep.sections for b in s.blocks if isinstance(b, Text) and "lowest ratio" in b.text]
    assert worst and all("No CATS export: compact results keep no round instances" in t for t in worst)
    assert not rep.attachments and ref.attachments  # the full form's worst rounds go out as CATS files
    why = [b.text for b in rep.section("Why the winners won").blocks if isinstance(b, Text)]
    assert why == [
        "Compact results (`--results compact`) keep no `decisions` table (one row per winning bid, with its "
        "utility's terms): run with `--results full` to explain the winners."
    ]


def _design(tmp_path: Path, results: str) -> Path:
    path = tmp_path / f"{results}.toml"
    path.write_text(
        '[experiment]\nscenario = "shift"\nepisodes = 1\n[options]\nmethods = ["paper"]\n'
        f'cycles = 300\noracle = "off"\ncadence = "event"\nresults = "{results}"\n'
        '[factors]\n"workflow.demand" = [1.5]\n'
    )
    return path


def test_a_compact_experiment_draws_the_shift_traces_and_refuses_a_change_of_form(tmp_path):
    out = tmp_path / "out"
    run_experiment(load_design(_design(tmp_path, "compact"), out=out), workers=1, progress=False)
    cell = out / "cells" / "workflow.demand=1.5"
    assert "cycles" not in list_tables(cell) and "trace" in list_tables(cell)
    section = build_experiment_report(out).section("Shift")
    images = [b for b in section.blocks if isinstance(b, Image)]
    assert "shift_traces_paper" in {i.name for i in images}
    with pytest.raises(ExperimentError, match=r"in the 'compact' form and the design writes the 'full' form"):
        run_experiment(load_design(_design(tmp_path, "full"), out=out), workers=1, progress=False)


def test_the_form_is_not_a_factor(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[experiment]\nscenario = "shift"\nepisodes = 1\n[factors]\nresults = ["full", "compact"]\n')
    with pytest.raises(ExperimentError, match=r"'factors\.results': the results form is one for the whole design"):
        load_design(path)
    path.write_text('[experiment]\nscenario = "shift"\nepisodes = 1\n[options]\nresults = "tiny"\n')
    with pytest.raises(ExperimentError, match=r"'options\.results' must be full or compact"):
        load_design(path)


def test_the_summary_files_are_the_same_json(runs):
    full, compact = runs
    a = json.loads((full / "summaries" / "method=paper" / "episode=00000.json").read_text())
    b = json.loads((compact / "summaries" / "method=paper" / "episode=00000.json").read_text())
    assert a["summary"] == b["summary"] and a["tables"] != b["tables"]
    assert str(pq.read_schema(table_path(compact, "trace", ("paper", 0))).field("fatigue").type) == "float"


def test_an_unknown_form_is_refused_before_any_episode(tmp_path):
    from fatigue_auction.validation.campaign.engine import CampaignError

    with pytest.raises(CampaignError, match=r"results form: must be one of full, compact, got 'tiny'"):
        _campaign(tmp_path / "out", "tiny")
    assert not (tmp_path / "out").exists()
