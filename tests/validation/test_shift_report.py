"""The experiment report's shift section, on synthetic campaigns with planted answers: the traces, the
throughput-against-peak figure, the shield check, and the round sizes and latency at the highest demand."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from fatigue_auction.validation.analysis import shift_report
from fatigue_auction.validation.analysis.experiment_report import (
    build_experiment_report,
    summarise,
    write_experiment_report,
)
from fatigue_auction.validation.analysis.report import Image, Table, Text, fmt
from fatigue_auction.validation.analysis.stats import describe
from fatigue_auction.validation.campaign.experiment import (
    PLAN_FILE,
    cell_dir,
    cell_options,
    cell_scenario,
    load_design,
    plan_record,
    run_experiment,
)
from fatigue_auction.validation.campaign.results import (
    EpisodeOutput,
    EpisodeSpec,
    Manifest,
    ResultsWriter,
    read_episodes,
    read_table,
    table_path,
)

CYCLES = 2500  # > TRACE_POINTS: the traces are binned
EPISODES = 2
METHODS = ["baseline", "paper", "paper+shield"]
THRESHOLD = 0.40  # the shift scenario's red_min: the shield's threshold "red"
PLANTED = ("demand=1", "paper+shield", 1, 0.4123)  # the one shielded episode above the threshold

DESIGN = """
[experiment]
name = "synthetic-shift"
scenario = "shift"
episodes = 2
[options]
methods = ["baseline", "paper"]
cycles = 2500
oracle = "off"
[factors]
"workflow.demand" = [1.0, 1.5]
"""


def _peak(cell: str, method: str, episode: int, planted: tuple | None = PLANTED) -> float:
    """The planted peak of each episode: shielded ones at or just below the threshold (one at it within
    float32's rounding), except the planted violation."""
    if planted is not None and (f"demand={cell}", method, episode) == planted[:3]:
        return planted[3]
    if method == "paper+shield":
        return float(np.float32(THRESHOLD)) if episode == 0 else 0.39
    return 0.45 + 0.01 * episode + (0.02 if method == "paper" else 0.0)


def _rounds(method: str, demand: float, episode: int, rng: np.random.Generator) -> dict[str, pa.Table]:
    """Rounds and their timings for an auction method (more tasks per round at high demand); none for the
    rule-based baseline."""
    if method == "baseline":
        return {
            "rounds": pa.table(
                {
                    "cycle": pa.array([], pa.int32()),
                    "n_tasks": pa.array([], pa.int32()),
                    "n_bids": pa.array([], pa.int32()),
                }
            ),
            "round_timings": pa.table(
                {
                    "cycle": pa.array([], pa.int32()),
                    "allocator_us": pa.array([], pa.float64()),
                    "oracle_us": pa.array([], pa.float64()),
                }
            ),
        }
    k = 200 + 50 * episode
    n_tasks = rng.integers(1, int(10 * demand), k).astype(np.int32)
    allocator_us = rng.lognormal(9, 1.5, k)  # some rounds above 100 ms
    return {
        "rounds": pa.table(
            {
                "cycle": np.arange(k, dtype=np.int32) * 5,
                "n_tasks": n_tasks,
                "n_bids": (n_tasks * 3 + rng.integers(0, 4, k)).astype(np.int32),
            }
        ),
        "round_timings": pa.table(
            {"cycle": np.arange(k, dtype=np.int32) * 5, "allocator_us": allocator_us, "oracle_us": np.full(k, math.nan)}
        ),
    }


def _episode(cell: str, demand: float, method: str, episode: int, humans: int, planted: tuple | None) -> EpisodeOutput:
    rng = np.random.default_rng([int(demand * 10), METHODS.index(method), episode])
    t = (np.arange(CYCLES) + 1) * 0.1
    each = {f"human{k}_fatigue": (0.1 + 0.2 * np.sin(t / 40 + k) ** 2).astype(np.float32) for k in range(humans)}
    peak = _peak(cell, method, episode, planted)
    each["human0_fatigue"][1234] = peak  # the planted peak, in one cycle (the binned trace must keep it)
    cycles = {
        "cycle": np.arange(CYCLES, dtype=np.int32),
        "t": t,
        "fatigue": np.max(np.vstack(list(each.values())), axis=0),
        **(each if humans > 1 else {}),
    }
    tasks = 900 + 100 * demand - 40 * (method == "paper+shield") + 5 * episode
    summary = {
        "cycles": CYCLES,
        "peak_fatigue": float(np.float32(peak)),
        "tasks_per_hour": tasks,
        "products_per_hour": tasks,  # a product is one task in the shift scenario
        "tasks_done": 60,
        "mean_fatigue": float(cycles["fatigue"].mean()),
        "intervention_rate_pct": 12.5 if method == "paper+shield" else math.nan,
    }
    return EpisodeOutput({"cycles": pa.table(cycles), **_rounds(method, demand, episode, rng)}, summary)


def _experiment(folder, humans: int = 3, planted: tuple | None = PLANTED):
    """A written experiment of two demand cells and three methods (paper+shield among them) with synthetic
    episodes, through the design's own cells, scenarios and plan record."""
    path = folder / "design.toml"
    path.write_text(DESIGN)
    out = folder / "out"
    design = load_design(path, out=out)
    record = plan_record(design)
    for cell in record["cells"]:
        cell["methods"] = METHODS
    out.mkdir()
    (out / PLAN_FILE).write_text(json.dumps(record, default=str))
    for cell in design.cells:
        demand = cell.levels["workflow.demand"]
        specs = [EpisodeSpec(m, e, e) for m in METHODS for e in range(EPISODES)]
        scenario = cell_scenario(design, cell)
        with ResultsWriter(cell_dir(out, cell)) as writer:
            writer.write_manifest(Manifest(scenario=scenario.data, options=cell_options(design, cell)), specs)
            for spec in specs:
                writer.write_episode(spec, _episode(f"{demand:g}", demand, spec.method, spec.episode, humans, planted))
            writer.write_episodes()
    return out


@pytest.fixture(scope="module")
def shift(tmp_path_factory):
    out = _experiment(tmp_path_factory.mktemp("shift"))
    return out, build_experiment_report(out)


def _blocks(section, kind):
    return [b for b in section.blocks if isinstance(b, kind)]


def _summaries(out, cell):
    return read_episodes(out / "cells" / cell)


def test_the_shift_section_comes_after_the_metric_sections(shift):
    _, report = shift
    titles = [s.title for s in report.sections]
    assert "Shift" in titles and titles.index("Shift") > titles.index("peak fatigue (the most tired human's)")
    assert titles.index("Shift") == len(titles) - 2 and titles[-1] == "Other metrics"


def test_products_per_hour_is_shown_once_as_tasks_per_hour(shift):
    _, report = shift
    titles = [s.title for s in report.sections]
    assert "throughput: completed tasks/h, whole episode" in titles
    assert not any("products/h" in t for t in titles)
    (note,) = _blocks(report.sections[-1], Text)
    assert "every product is one task" in note.text and "`products_per_hour` = `tasks_per_hour`" in note.text
    holds = next((t for t in note.text.split(". ") if "also holds" in t), "")
    assert "`products_per_hour`" not in holds  # not listed as a metric of its own either


def test_the_shield_check_finds_the_planted_violation(shift):
    _, report = shift
    section = report.section("Shift")
    sentence = next(b.text for b in _blocks(section, Text) if b.text.startswith("The shield check"))
    assert sentence.startswith("The shield check failed: 1 of 4 shielded episodes went above the threshold 0.4")
    assert "largest peak 0.4123" in sentence
    table = next(t for t in _blocks(section, Table) if t.title == "Shielded episodes above the threshold").frame
    assert table.to_dict("records") == [
        {"cell": "workflow.demand=1", "method": "paper+shield", "episode": "1", "peak": "0.4123", "threshold": "0.4"}
    ]


def test_the_shield_check_passes_within_float32_and_names_the_largest_peak(tmp_path):
    """Without the planted violation every shielded episode is at or below 0.4 (one at float32(0.4), which is
    above 0.4 by 6e-9: within the tolerance)."""
    out = _experiment(tmp_path, planted=None)
    section = build_experiment_report(out).section("Shift")
    sentence = next(b.text for b in _blocks(section, Text) if b.text.startswith("The shield check"))
    assert sentence.startswith(
        "The shield check: all 4 shielded episodes stayed at or below the threshold 0.4 (largest peak 0.4;"
    )
    assert not [t for t in _blocks(section, Table) if "above the threshold" in t.title]


def test_without_a_shielded_method_the_check_says_so(shift):
    out, _ = shift
    cells = shift_report.shift_cells(
        out, json.loads((out / PLAN_FILE).read_text()), {"workflow.demand=1.5": _summaries(out, "workflow.demand=1.5")}
    )
    plain = [dataclasses.replace(c, episodes=c.episodes[c.episodes["method"] != "paper+shield"]) for c in cells]
    assert shift_report.shield_blocks(plain) == [Text("The shield check: no shielded method ran in this experiment.")]


def test_the_round_tables_hold_numpys_percentiles_of_the_highest_demand_cell(shift):
    out, report = shift
    section = report.section("Shift")
    sizes = next(t for t in _blocks(section, Table) if t.title == "Tasks and bids per round").frame
    assert list(sizes["method"]) == ["paper", "paper+shield"]  # the baseline ran no rounds
    rounds = read_table(out / "cells" / "workflow.demand=1.5", "rounds")
    timings = read_table(out / "cells" / "workflow.demand=1.5", "round_timings")
    for _, row in sizes.iterrows():
        mine = rounds[rounds["method"] == row["method"]]
        assert row["rounds"] == str(len(mine))
        for column in ("n_tasks", "n_bids"):
            x = mine[column].to_numpy(float)
            assert row[f"{column} median"] == fmt(np.median(x))
            assert row[f"{column} p90"] == fmt(np.percentile(x, 90))
            assert row[f"{column} max"] == fmt(x.max())
    latency = next(t for t in _blocks(section, Table) if t.title == "Latency per round").frame
    budget = "% > 100 ms"  # the shift scenario's 10 Hz: 1 / frequency_hz
    for _, row in latency.iterrows():
        ms = timings.loc[timings["method"] == row["method"], f"{row['part']}_us"].to_numpy(float) / 1e3
        if row["part"] == "oracle":  # the oracle off: nothing timed
            assert (row["rounds timed"], row["median ms"], row[budget]) == ("0", "–", "–")
            continue
        assert row["p99 ms"] == fmt(np.percentile(ms, 99)) and row["max ms"] == fmt(ms.max())
        assert row[budget] == fmt(100 * float(np.mean(ms > 100.0))) and 0 < np.mean(ms > 100.0) < 1
    assert any(
        t.text.startswith("Round sizes and latency") and "cell `workflow.demand=1.5`" in t.text
        for t in _blocks(section, Text)
    )
    # the oracle was off: the coalition rounds' gap says why it has no table
    assert _blocks(section, Text)[-1].text.startswith("Optimality gap of the coalition rounds: no round was checked")
    assert "shift_round_sizes" in {i.name for i in _blocks(section, Image)}


def test_the_traces_are_drawn_per_method_pair_and_binned_by_their_maximum(shift):
    out, report = shift
    images = {i.name: i for i in _blocks(report.section("Shift"), Image)}
    assert {"shift_traces_baseline", "shift_traces_paper_paper_shield", "shift_throughput_vs_peak"} <= set(images)
    caption = images["shift_traces_paper_paper_shield"].caption
    assert "paper beside paper+shield" in caption and "maximum over 3 cycles (0.3 s)" in caption
    cells = shift_report.shift_cells(
        out,
        json.loads((out / PLAN_FILE).read_text()),
        {c: _summaries(out, c) for c in ("workflow.demand=1", "workflow.demand=1.5")},
    )
    focus = shift_report.focus_cell(json.loads((out / PLAN_FILE).read_text()), cells)
    assert focus.name == "workflow.demand=1.5" and focus.humans == [
        "human0_fatigue",
        "human1_fatigue",
        "human2_fatigue",
    ]
    assert focus.threshold == pytest.approx(THRESHOLD) and focus.h == pytest.approx(0.1)
    hours, humans, every = shift_report._trace(focus, "paper")
    assert every == 3 and len(hours) == math.ceil(CYCLES / 3) and hours[0] == pytest.approx(0.1 / 3600)
    assert humans["human0"].max() == pytest.approx(_peak("1.5", "paper", 0))  # the one-cycle peak survives
    written = write_experiment_report(out)
    files = {p.name for p in (out / "report_files").iterdir()}
    assert {"shift_traces_paper_paper_shield.png", "shift_throughput_vs_peak.png"} <= files
    assert "## Shift\n" in written[1].read_text()


def test_an_unreadable_trace_is_named_and_the_rest_stands(shift, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(shift[0], out)
    table_path(out / "cells" / "workflow.demand=1.5", "cycles", ("paper", 0)).write_bytes(b"not parquet")
    section = build_experiment_report(out).section("Shift")
    assert any(
        b.text.startswith("No trace of `paper`: its cycles file could not be read") for b in _blocks(section, Text)
    )
    caption = next(i.caption for i in _blocks(section, Image) if i.name == "shift_traces_paper_paper_shield")
    assert caption.startswith("Each human's fatigue over the shift, paper+shield.")  # the trace that was read


def test_downsampling_keeps_every_maximum():
    x = np.array([0.1, 0.5, 0.2, 0.9, 0.3, 0.0, 0.7])
    assert shift_report.downsample_max(x, 3).tolist() == [0.5, 0.9, 0.7]  # the short last bin too
    assert shift_report.downsample_max(x, 1).tolist() == x.tolist()
    rng = np.random.default_rng(0)
    y = rng.random(10_001)
    assert shift_report.downsample_max(y, 7).max() == y.max()


def test_method_pairs_put_a_method_beside_its_shield():
    assert shift_report.method_pairs(["paper+shield", "baseline", "paper", "los+shield"]) == [
        ["paper", "paper+shield"],
        ["baseline"],
        ["los+shield"],
    ]


def test_the_tradeoff_points_are_the_summary_means_and_intervals(shift):
    out, _ = shift
    frame = summarise(out)
    plan = json.loads((out / PLAN_FILE).read_text())
    cells = shift_report.shift_cells(out, plan, {c["name"]: _summaries(out, c["name"]) for c in plan["cells"]})
    points = shift_report.tradeoff_points(frame, cells)
    assert len(points) == 6 and points["shielded"].sum() == 2
    row = points[(points["cell"] == "workflow.demand=1.5") & (points["method"] == "paper")].iloc[0]
    ep = _summaries(out, "workflow.demand=1.5")
    ep = ep[ep["method"] == "paper"]
    assert row["x_mean"] == pytest.approx(ep["peak_fatigue"].mean()) and row["y_mean"] == ep["tasks_per_hour"].mean()
    ci = describe(ep["tasks_per_hour"])
    assert (row["y_ci_low"], row["y_ci_high"]) == pytest.approx((ci.ci_low, ci.ci_high))
    assert row["label"] == "demand=1.5" and row["base"] == "paper"


def test_a_metric_no_episode_measured_has_no_section_and_a_partial_one_has(shift):
    _, report = shift
    titles = [s.title for s in report.sections]
    assert "shield interventions (% of human proposals)" in titles  # measured by paper+shield only
    assert "mean welfare / optimum of the checked rounds" not in titles  # no ratio_mean column at all
    assert "`ratio_mean`" in report.section("Other metrics").blocks[0].text
    interventions = report.section("shield interventions (% of human proposals)")
    table = next(t for t in _blocks(interventions, Table)).frame
    assert list(table.loc[table["method"] == "paper+shield", "mean ± 95 % CI"]) == ["12.5 ± 0", "12.5 ± 0"]


def test_one_human_has_no_shift_section(tmp_path):
    out = _experiment(tmp_path, humans=1)
    report = build_experiment_report(out)
    assert "Shift" not in [s.title for s in report.sections]
    assert "## Shift" not in write_experiment_report(out)[1].read_text()


@pytest.mark.slow
def test_a_real_shift_experiment_has_the_section(tmp_path):
    """Real episodes of the 3-human shift cell, a few hundred cycles: the tables the section reads are the
    ones episodes write (the per-human columns, rounds, round timings)."""
    path = tmp_path / "real.toml"
    path.write_text(
        '[experiment]\nscenario = "shift"\nepisodes = 1\n[options]\nmethods = ["baseline", "paper"]\n'
        'cycles = 300\noracle = "off"\ncadence = "event"\n[factors]\n"workflow.demand" = [1.5]\n'
    )
    out = tmp_path / "out"
    run_experiment(load_design(path, out=out), workers=1, progress=False)
    section = build_experiment_report(out).section("Shift")
    texts = [b.text for b in _blocks(section, Text)]
    assert "The shield check: no shielded method ran in this experiment." in texts
    sizes = next(t for t in _blocks(section, Table) if t.title == "Tasks and bids per round").frame
    rounds = read_table(out / "cells" / "workflow.demand=1.5", "rounds", methods=["paper"])
    assert list(sizes["method"]) == ["paper"] and sizes["rounds"].item() == str(len(rounds)) != "0"
    assert {"shift_traces_baseline", "shift_traces_paper", "shift_throughput_vs_peak"} <= {
        i.name for i in _blocks(section, Image)
    }


def test_the_coalition_gap_splits_rounds_with_and_without_joint_bids():
    from fatigue_auction.validation.analysis.shift_report import coalition_gap_table

    rounds = pd.DataFrame(
        {
            "method": ["paper"] * 5 + ["exact"],
            "ratio": [0.5, 1.0, 0.9, 1.0, math.nan, 1.0],
            "bid_partner": [[-1, 3], [4, -1], [-1], [-1, -1], [3], [-1, 4]],
        }
    )
    table = coalition_gap_table(rounds, ["paper", "exact", "local_search"]).set_index(["method", "rounds"])
    joint, alone = table.loc[("paper", "with joint bids")], table.loc[("paper", "without")]
    assert (joint["checked"], joint["mean ratio"], joint["min ratio"], joint["% below 1"]) == (2, 0.75, 0.5, 50.0)
    assert (alone["checked"], alone["mean ratio"], alone["% below 1"]) == (2, 0.95, 50.0)  # the NaN is unchecked
    assert table.loc[("exact", "with joint bids")]["% below 1"] == 0.0 and len(table) == 3
