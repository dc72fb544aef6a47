"""Experiments as data: the design file, its cells, one campaign per cell, the report comparing them."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from fatigue_auction.validation.analysis.experiment_report import SUMMARY_FILE, cell_table, metrics
from fatigue_auction.validation.campaign.experiment import (
    DEFAULT_CELL,
    HASH_CHARS,
    MAX_NAME,
    ExperimentError,
    Factor,
    cell_name,
    cross_product,
    load_design,
    plan_cells,
    run_experiment,
)
from fatigue_auction.validation.campaign.results import read_episodes, read_manifest

REPO = Path(__file__).resolve().parents[2]
CYCLES = 150

TINY = f"""
[experiment]
name = "tiny"
scenario = "base.toml"
episodes = 1
seed = 3
out = "unused"

[options]
methods = ["baseline", "paper"]
cycles = {CYCLES}
oracle = "off"

[factors]
"workflow.takt_s" = [30.0, 20.0]
"""


def bundled(name: str) -> Path:
    """A design file of the checkout's experiments/ folder (example inputs, not in the wheel)."""
    path = REPO / "experiments" / name
    if not path.is_file():
        pytest.skip("not run from a checkout")
    return path


def write(folder: Path, text: str, name: str = "design.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------ pure


def test_cross_product_varies_the_first_factor_slowest():
    factors = [Factor("workflow.takt_s", (30.0, 20.0)), Factor("bids.bundle_size", (1, 2, 3))]
    assert cross_product(factors) == [
        {"workflow.takt_s": 30.0, "bids.bundle_size": 1},
        {"workflow.takt_s": 30.0, "bids.bundle_size": 2},
        {"workflow.takt_s": 30.0, "bids.bundle_size": 3},
        {"workflow.takt_s": 20.0, "bids.bundle_size": 1},
        {"workflow.takt_s": 20.0, "bids.bundle_size": 2},
        {"workflow.takt_s": 20.0, "bids.bundle_size": 3},
    ]
    assert cross_product([]) == [{}]


def test_cell_names_are_readable_sorted_by_key_and_stable():
    assert cell_name({"workflow.takt_s": 30.0, "bids.bundle_size": 2}) == "bids.bundle_size=2,workflow.takt_s=30"
    assert cell_name({"bids.bundle_size": 2, "workflow.takt_s": 30.0}) == "bids.bundle_size=2,workflow.takt_s=30"
    assert cell_name({"methods": ["baseline", "paper"], "oracle": "off"}) == "methods=baseline+paper,oracle=off"
    assert cell_name({"auction.w1": 0.1 + 0.2, "x.flag": True}) == "auction.w1=0.3,x.flag=true"
    assert cell_name({}) == DEFAULT_CELL


def test_unsafe_or_long_cell_names_get_a_hash_and_stay_distinct():
    unsafe = cell_name({"x.name": "a/b c"})
    assert re.fullmatch(rf"x\.name=a-b-c-[0-9a-f]{{{HASH_CHARS}}}", unsafe)
    assert unsafe != cell_name({"x.name": "a-b-c"}) == "x.name=a-b-c"
    bases = [[0.0, 0.0, 0.75], [1.2, 0.0, 0.75]]
    nested = cell_name({"cell.robot_bases": bases})  # '+' joins the flattened numbers: readable, safe
    assert nested == "cell.robot_bases=0+0+0.75+1.2+0+0.75"
    long_a = cell_name({f"section.key_{i}": 1000.5 + i for i in range(8)})
    long_b = cell_name({**{f"section.key_{i}": 1000.5 + i for i in range(7)}, "section.key_7": 9.0})
    assert len(long_a) <= MAX_NAME and len(long_b) <= MAX_NAME and long_a != long_b
    assert long_a.startswith("section.key_0=1000.5,") and re.search(rf"-[0-9a-f]{{{HASH_CHARS}}}$", long_a)
    assert long_a == cell_name({f"section.key_{i}": 1000.5 + i for i in reversed(range(8))})


def test_option_factors_set_run_options_and_scenario_factors_the_scenario():
    cells = plan_cells(
        [Factor("oracle", ("highs", "off")), Factor("auction.w3", (0.6,))], {"methods": ["paper"], "cycles": 100}
    )
    assert [c.name for c in cells] == ["auction.w3=0.6,oracle=highs", "auction.w3=0.6,oracle=off"]
    assert cells[1].run == {"methods": ["paper"], "cycles": 100, "oracle": "off"}
    assert cells[1].overrides == {"auction.w3": 0.6}


# ------------------------------------------------------------------------------------------ the file


def test_a_design_file_parses_dotted_keys_either_way(tmp_path):
    path = write(
        tmp_path,
        """
[experiment]
episodes = 2
[factors]
methods = [["baseline", "paper"], "los"]
cycles = [100, 200]
[factors.bids]
bundle_size = [1, 2]
""",
    )
    design = load_design(path)
    assert design.name == "design" and design.seed == 1 and design.out == Path("results-design")
    assert [f.key for f in design.factors] == ["methods", "cycles", "bids.bundle_size"]
    assert len(design.cells) == 8
    assert design.cells[0].name == "bids.bundle_size=1,cycles=100,methods=baseline+paper"
    assert design.cells[-1].run == {"methods": ["los"], "cycles": 200}
    over = load_design(path, episodes=5, seed=9, out=tmp_path / "o")
    assert (over.episodes, over.seed, over.out) == (5, 9, tmp_path / "o")
    with pytest.raises(ExperimentError, match=r"--cycles: the episode length is a factor here \('factors.cycles'\)"):
        load_design(path, cycles=50)


@pytest.mark.parametrize(
    "text, key",
    [
        ('[experiment]\nepisodes = 1\n[factors]\n"workflow.takt" = [30.0]', "unknown key 'workflow.takt'"),
        (
            '[experiment]\nepisodes = 1\n[factors]\n"workflow.takt_s" = ["fast"]',
            "key 'workflow.takt_s' must be a number",
        ),
        ("[experiment]\nepisodes = 1\n[factors]\nspeed = [1, 2]", "unknown option 'factors.speed'"),
        ("[experiment]\nepisodes = 1\n[options]\nspeed = 2", "unknown option 'options.speed'"),
        ('[experiment]\nepisodes = 1\n[factors]\n"workflow.takt_s" = []', "'factors.workflow.takt_s' has no levels"),
        (
            '[experiment]\nepisodes = 1\n[factors]\n"workflow.takt_s" = [30.0]\n[factors.workflow]\ntakt_s = [20.0]',
            "factor 'workflow.takt_s' is given twice",
        ),
        (
            "[experiment]\nepisodes = 1\n[options]\ncycles = 100\n[factors]\ncycles = [100, 200]",
            "'cycles' is given twice",
        ),
        (
            "[experiment]\nepisodes = 1\n[options]\nhours = 1\n[factors]\ncycles = [100]",
            "episode length is given twice",
        ),
        ('[experiment]\nepisodes = 1\n[factors]\n"workflow.takt_s" = [30, 30.0]', "level '30' is listed twice"),
        (
            '[experiment]\nepisodes = 1\n[options]\nmethods = ["baseline", "magic"]',
            "'options.methods': unknown method 'magic'",
        ),
        (
            '[experiment]\nepisodes = 1\n[factors]\nmethods = [["paper"], ["magic"]]',
            r"'factors.methods\[1\]': unknown method 'magic'",
        ),
        ('[experiment]\nepisodes = 1\n[options]\noracle = "gurobi"', "'options.oracle' must be highs, cvxpy or off"),
        ("[experiment]\nepisodes = 0", "'experiment.episodes' must be an integer >= 1"),
        ("[experiment]\nseed = 1", "'experiment.episodes' is missing"),
        ("[experiment]\nepisodes = 1\nruns = 3", "unknown key 'experiment.runs'"),
        ("[experiment]\nepisodes = 1\n[cells]\na = 1", r"unknown section \[cells\]"),
        ('[experiment]\nepisodes = 1\nscenario = "nowhere.toml"', "experiment.scenario: .*not found"),
        (
            '[experiment]\nepisodes = 1\nscenario = "cell_9x9"',
            "experiment.scenario: cell_9x9: no such bundled scenario",
        ),
        ("[experiment\nepisodes = 1", "not valid TOML"),
    ],
)
def test_a_bad_design_fails_naming_the_file_and_the_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ExperimentError) as info:
        load_design(path)
    assert str(path) in str(info.value)
    assert re.search(key, str(info.value)), str(info.value)


def test_an_impossible_value_fails_before_any_episode_naming_the_cell_and_key(tmp_path, cli):
    path = write(
        tmp_path,
        '[experiment]\nepisodes = 1\nout = "never"\n[options]\noracle = "off"\ncycles = 10\n'
        '[factors]\n"workflow.takt_s" = [30.0, -1.0]\n',
    )
    code, _, err = cli("experiment", path, "--out", tmp_path / "out", "--no-progress")
    assert code == 2
    assert str(path) in err and "cell 'workflow.takt_s=-1'" in err and "takt_s: must be > 0" in err
    assert not (tmp_path / "out").exists()  # checked before anything was written
    code, _, err = cli("experiment", tmp_path / "missing.toml")
    assert code == 2 and "design file not found" in err


def test_an_event_engine_needs_the_event_cadence(tmp_path):
    from fatigue_auction.validation.campaign.experiment import check_design

    path = write(
        tmp_path, '[experiment]\nepisodes = 1\n[options]\nengine = "event"\n[factors]\ncadence = ["event", "cycle"]\n'
    )
    with pytest.raises(ExperimentError, match="cell 'cadence=cycle': engine 'event' needs the event cadence"):
        check_design(load_design(path), tmp_path / "out")


def test_the_bundled_designs_load():
    example = load_design(bundled("example.toml"))
    assert len(example.cells) == 4 and example.options["oracle"] == "off"
    study = load_design(bundled("study.toml"))
    assert [c.name for c in study.cells] == [DEFAULT_CELL]
    assert (study.episodes, study.seed, study.options["methods"]) == (1000, 1, ["baseline", "paper"])
    assert study.scenario.data["episode"]["cycles"] == 2500 and study.scenario.data["oracle"]["every"] == 1


# ------------------------------------------------------------------------------------------ running


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 2-cell experiment (takt 30 and 20 s), 1 episode of 150 cycles per cell and method, oracle off."""
    folder = tmp_path_factory.mktemp("experiment")
    (folder / "base.toml").write_text("[auction]\nw3 = 0.55\n")
    path = write(folder, TINY)
    out = folder / "out"
    first = run_experiment(load_design(path, out=out), workers=2, progress=False)
    from fatigue_auction.validation.analysis.experiment_report import write_experiment_report

    written = write_experiment_report(out)
    return folder, path, out, first, written


def test_each_cell_is_a_campaign_with_its_manifest(tiny):
    _, _, out, first, _ = tiny
    assert first.done == 4 and first.skipped == 0 and first.failed == 0
    for takt in (30.0, 20.0):
        cell = out / "cells" / f"workflow.takt_s={takt:g}"
        manifest = read_manifest(cell)
        assert manifest["scenario"]["workflow"]["takt_s"] == takt
        assert manifest["scenario"]["auction"]["w3"] == 0.55  # the design's scenario file, relative to it
        assert manifest["options"]["cycles"] == CYCLES and manifest["options"]["oracle"] == "off"
        assert sorted(read_episodes(cell)["method"]) == ["baseline", "paper"]
    plan = json.loads((out / "experiment.json").read_text())
    assert [c["name"] for c in plan["cells"]] == ["workflow.takt_s=30", "workflow.takt_s=20"]
    # common random numbers: both cells ran the same episode seed
    seeds = {
        c: read_episodes(out / "cells" / c)["seed"].unique().tolist()
        for c in ("workflow.takt_s=30", "workflow.takt_s=20")
    }
    assert seeds["workflow.takt_s=30"] == seeds["workflow.takt_s=20"]


def test_the_report_has_a_row_per_cell_and_method_with_the_factor_levels(tiny):
    _, _, out, _, written = tiny
    assert [p.name for p in written] == ["report.html", "report.md"]
    text = (out / "report.md").read_text()
    labels = dict(metrics())
    section = text.split(f"## {labels['mean_fatigue']}\n", 1)[1].split("\n## ", 1)[0]
    rows = [line.split(" | ") for line in section.splitlines() if re.match(r"\| (30|20) \|", line)]
    assert [(r[0].strip("| "), r[1]) for r in rows] == [
        ("30", "baseline"),
        ("30", "paper"),
        ("20", "baseline"),
        ("20", "paper"),
    ]
    summary = pd.read_parquet(out / SUMMARY_FILE)
    mine = summary[summary["metric"] == "mean_fatigue"]
    assert len(mine) == 4 and (mine["n"] == 1).all()
    ep = read_episodes(out / "cells" / "workflow.takt_s=20")
    value = mine[(mine["workflow.takt_s"] == "20") & (mine["method"] == "paper")]["mean"].item()
    assert value == ep.loc[ep["method"] == "paper", "mean_fatigue"].item()
    assert f"{value:.4g}" in rows[3][3]
    table = cell_table(out, "tasks_per_hour", ["n", "mean"])
    assert list(table.columns) == ["cell", "workflow.takt_s", "method", "n", "mean"] and len(table) == 4
    for metric in ("tasks_per_hour", "products_per_hour", "collision_free_pct", "peak_fatigue"):
        assert f"## {labels[metric]}\n" in text
    # 150 cycles end before the warm-up, and the oracle is off: no episode measured these, no section
    for metric in ("tasks_per_hour_steady", "ratio_mean"):
        assert f"## {labels[metric]}\n" not in text and f"`{metric}`" in text.split("## Other metrics\n")[1]
    assert "## Shift" not in text  # one human
    assert "<table>" in (out / "report.html").read_text()


def test_a_rerun_runs_nothing_new(tiny, cli):
    _, path, out, _, _ = tiny
    before = {p: p.stat().st_mtime_ns for p in (out / "cells").rglob("part-0.parquet")}
    code, stdout, _ = cli("experiment", path, "--out", out, "--no-progress", "--workers", "2")
    assert code == 0
    assert "0 episodes run, 4 already done, 0 failed" in stdout
    assert {p: p.stat().st_mtime_ns for p in (out / "cells").rglob("part-0.parquet")} == before


def test_a_change_that_would_alter_an_existing_cell_is_refused(tiny, cli, tmp_path):
    folder, _, out, _, _ = tiny
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    changed = write(folder, TINY.replace(f"cycles = {CYCLES}", "cycles = 100"), "changed.toml")
    code, _, err = cli("experiment", changed, "--out", copy, "--no-progress")
    assert code == 2
    assert str(changed) in err and "cell 'workflow.takt_s=30'" in err
    assert "'options.cycles' (150 there, 100 now)" in err
    # a changed level of a scenario key, through the design's scenario file
    (folder / "base2.toml").write_text("[auction]\nw3 = 0.6\n")
    rescaled = write(folder, TINY.replace('"base.toml"', '"base2.toml"'), "rescaled.toml")
    with pytest.raises(
        ExperimentError, match=r"cell 'workflow.takt_s=30'.*'scenario.auction.w3' \(0.55 there, 0.6 now\)"
    ):
        run_experiment(load_design(rescaled, out=copy), progress=False)
    reseeded = write(folder, TINY.replace("seed = 3", "seed = 4"), "reseeded.toml")
    with pytest.raises(ExperimentError, match="another seed"):
        run_experiment(load_design(reseeded, out=copy), progress=False)
    # nothing was run or rewritten by the refused designs
    assert json.loads((copy / "experiment.json").read_text())["options"]["cycles"] == CYCLES
    assert sorted(p.name for p in (copy / "cells").iterdir()) == ["workflow.takt_s=20", "workflow.takt_s=30"]
    # a new level is a new cell: the existing ones are kept and skipped
    more = write(folder, TINY.replace("[30.0, 20.0]", "[30.0, 20.0, 15.0]"), "more.toml")
    result = run_experiment(load_design(more, out=copy), workers=2, progress=False)
    assert (result.done, result.skipped) == (2, 4)


@pytest.mark.slow
def test_the_study_design_is_the_run_command_s_campaign(tmp_path, cli):
    """experiments/study.toml at a tiny size writes the campaign `fatigue-auction run` writes for the study's
    flags: the same manifest (so each resumes the other) and the same episodes."""
    exp = tmp_path / "exp"
    code, _, err = cli(
        "experiment",
        bundled("study.toml"),
        "--episodes",
        "1",
        "--cycles",
        "100",
        "--out",
        exp,
        "--no-progress",
        "--workers",
        "2",
    )
    assert code == 0, err
    cell = exp / "cells" / DEFAULT_CELL
    run = tmp_path / "run"
    code, _, err = cli(
        "run",
        "--episodes",
        "1",
        "--cycles",
        "100",
        "--methods",
        "baseline,paper",
        "--out",
        run,
        "--no-progress",
        "--no-report",
        "--workers",
        "2",
    )
    assert code == 0, err
    a, b = read_manifest(cell), read_manifest(run)
    for key in ("scenario", "options", "episodes", "pseudonym_key", "methods"):
        assert a[key] == b[key], key
    assert a["options"]["oracle"] == "highs" and a["scenario"]["oracle"]["every"] == 1
    pd.testing.assert_frame_equal(read_episodes(cell), read_episodes(run))
    code, stdout, _ = cli(
        "run",
        "--episodes",
        "1",
        "--cycles",
        "100",
        "--methods",
        "baseline,paper",
        "--out",
        cell,
        "--no-progress",
        "--no-report",
    )
    assert code == 0 and "0 episodes run, 2 already done" in stdout


def test_the_report_command_writes_an_experiment_s_comparison(tiny, cli):
    _, _, out, _, _ = tiny
    (out / "report.md").unlink()
    code, stdout, _ = cli("report", out)
    assert code == 0 and "report.md" in stdout
    assert "## Experiment\n" in (out / "report.md").read_text()
    code, _, err = cli("report", out, "--markdown", out / "x.md")
    assert code == 2 and "always" in err


@pytest.mark.parametrize(
    "name",
    [
        "example.toml",
        "study.toml",
        "shift.toml",
        "shift-pilot.toml",
        "shift-robustness.toml",
        "shift-robustness-pilot.toml",
    ],
)
def test_every_bundled_design_is_valid(name):
    """Each design of experiments/ loads and plans its cells (checked, not run)."""
    from fatigue_auction.validation.campaign.experiment import load_design

    design = load_design(bundled(name))
    assert design.cells


def test_the_robustness_design_crosses_spread_model_and_demand():
    from fatigue_auction.validation.campaign.experiment import load_design

    design = load_design(bundled("shift-robustness.toml"))
    levels = {
        (c.overrides["human.parameter_spread.cv"], c.overrides["shield.model"], c.overrides["workflow.demand"])
        for c in design.cells
    }
    assert levels == {
        (cv, model, demand)
        for cv in (0.0, 0.1, 0.2, 0.3)
        for model in ("nominal", "conservative", "estimated")
        for demand in (1.0, 1.5)
    }
    assert all(c.overrides["observation.rate_hz"] == 1.0 for c in design.cells)
