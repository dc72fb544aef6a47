"""The allocator plugging guide's worked example end to end (README, "Plugging your own allocator"): its
module runs a campaign with the oracle's check, the shield, the report, ``gap`` and ``atlas``; the allocator
that is wrong on the check instance is refused before any episode, and the one that is wrong on some rounds
is refused in the run, naming the round, with the README's very messages."""

from __future__ import annotations

import hashlib
import json
import shlex
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fatigue_auction.allocators import WDPInstance
from fatigue_auction.allocators.plugged import plug
from fatigue_auction.validation.cli.main import main

# Whole campaigns: with the slow tests (CI runs them), to keep the default run short.
pytestmark = pytest.mark.slow

README = Path(__file__).resolve().parents[2] / "README.md"
SHORT = ["--episodes", "1", "--workers", "1", "--no-progress"]
GOOD = "paper,my_allocators:best_first,my_allocators:best_first+shield"


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory, readme) -> Iterator[Path]:
    """The README's module saved as a user would, in the directory the commands run from."""
    folder = tmp_path_factory.mktemp("user")
    (folder / "my_allocators.py").write_text(readme("allocator-example", "my_allocators.py"))
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        patch.syspath_prepend(str(folder))  # (restores sys.path afterwards, with what the import added)
        yield folder
    plug.cache_clear()


def run(*argv: object) -> tuple[int, str, str]:
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def campaign(example: Path) -> Path:
    out = example / "results"
    code, _, err = run("run", *SHORT, "--cycles", "300", "--methods", GOOD, "--out", out)
    assert code == 0, err
    return out


def test_the_plugged_methods_are_checked_by_the_oracle_every_round(campaign):
    rounds = pd.read_parquet(campaign / "rounds")
    best = rounds[rounds["method"] == "my_allocators.best_first"]
    assert len(best) > 10 and (best["allocator"] == "my_allocators.best_first").all()
    assert (best["status"] == "optimal").all()
    assert (best["welfare"] <= best["optimum"] + 1e-9).all() and (best["ratio"] <= 1 + 1e-12).all()
    # Two paths to the same welfare: the function again on each logged instance (the study's rounds have no
    # joint bids and no XOR groups).
    from my_allocators import best_first

    for row in best.itertuples():
        inst = WDPInstance(
            n_tasks=row.n_tasks,
            n_agents=len(row.capacities),
            bid_agent=row.bid_agent,
            bid_ptr=row.bid_ptr,
            bid_tasks=row.bid_tasks,
            values=row.bid_values,
            durations=row.bid_durations,
            capacities=row.capacities,
            xor_group=np.full(len(row.bid_values), -1),
        )
        assert best_first(inst).welfare == pytest.approx(row.welfare, rel=1e-12)
    shielded = rounds[rounds["method"] == "my_allocators.best_first+shield"]
    assert len(shielded) > 10 and (shielded["ratio"] <= 1 + 1e-12).all()
    proposals = pd.read_parquet(campaign / "proposals")
    assert set(proposals["method"]) == {"my_allocators.best_first+shield"}  # only the shielded method's


def test_the_manifest_records_the_import_path_and_the_source(campaign, example):
    record = json.loads((campaign / "manifest.json").read_text())
    assert record["methods"] == ["my_allocators.best_first", "my_allocators.best_first+shield", "paper"]
    source = hashlib.sha256((example / "my_allocators.py").read_bytes()).hexdigest()
    assert record["allocators"] == {
        "my_allocators.best_first": {
            "target": "my_allocators:best_first",
            "distribution": "",
            "version": "",
            "source_sha256": source,
        }
    }


def test_the_report_and_a_rerun(campaign):
    html = (campaign / "report.html").read_text()
    assert "my_allocators.best_first+shield" in html
    code, out, err = run("run", *SHORT, "--cycles", "300", "--methods", GOOD, "--out", campaign, "--no-report")
    assert code == 0 and "0 episodes run, 3 already done" in out, err


def test_gap_and_atlas_take_the_plugged_allocator(example):
    code, out, err = run("gap", "--allocators", "paper,my_allocators:best_first", "--json")
    assert code == 0, err
    scores = {i["file"]: i["allocators"] for i in json.loads(out)["instances"]}
    # {t1} at 1.01 against {t1, t2} at 2.00: by whole value the bundle wins, the optimum; b/|S| takes {t1}.
    assert scores["witness_paper_half.txt"]["my_allocators.best_first"]["ratio"] == 1.0
    assert scores["witness_paper_half.txt"]["paper"]["ratio"] == pytest.approx(0.505)
    assert all(s["my_allocators.best_first"]["ratio"] <= 1 + 1e-12 for s in scores.values())
    out_dir = example / "atlas"
    argv = ["--sizes", "20x100", "--instances", "1", "--distributions", "regions", "--out", out_dir, "--quiet"]
    code, _, err = run("atlas", "--allocators", "paper,my_allocators:best_first", *argv)
    assert code == 0, err
    rows = pd.read_parquet(out_dir / "gap-atlas.parquet")
    assert (rows["ratio_my_allocators.best_first"] <= 1 + 1e-12).all() and len(rows) == 1
    code, _, err = run("gap", "--allocators", "my_allocators:ignores_horizon")
    assert code == 2 and "agent 0 uses 12.0 > capacity 10.0" in err


def readme_run(block: str) -> tuple[list[str], list[str]]:
    """The README's ``$ fatigue-auction ...`` command of a block (its arguments) and the lines it prints."""
    lines = block.strip().splitlines()
    assert lines[0].startswith("$ fatigue-auction ")
    return shlex.split(lines[0])[2:], [line for line in lines[1:] if line != "..."]


def test_an_allocator_wrong_on_the_check_instance_is_refused_before_any_episode(example, readme):
    argv, printed = readme_run(readme("allocator-example", "refused"))
    out = example / "refused"
    code, _, err = run(*argv, "--out", out, *SHORT)
    assert code == 2 and err.strip() == printed[0]
    assert not out.exists()


def test_an_allocator_wrong_on_a_round_is_refused_naming_the_round(example, readme):
    argv, printed = readme_run(readme("allocator-example", "refused in a run"))
    out = example / "overbooked"
    code, text, err = run(*argv, "--out", out, "--workers", "1", "--no-progress", "--no-report")
    assert code == 1 and "1 episodes run, 0 already done, 1 failed" in text
    assert printed[0] in err.splitlines(), err
    (failure,) = (out / "failures").rglob("*.json")
    assert (
        "on round 1 of the episode (cycle 76, t = 7.6 s; 2 tasks, 5 bids)" in json.loads(failure.read_text())["error"]
    )
    paper = pd.read_parquet(out / "rounds")
    assert set(paper["method"]) == {"paper"}  # the other method's episode was written


def test_an_experiment_takes_a_plugged_method_and_its_report_shows_it(example):
    design = example / "plugged.toml"
    design.write_text(
        '[experiment]\nname = "plugged"\nscenario = "paper"\nepisodes = 1\nseed = 1\nout = "results-plugged"\n\n'
        '[options]\nmethods = ["paper", "my_allocators:best_first"]\ncycles = 200\noracle = "highs"\n\n'
        '[factors]\n"bids.bundle_size" = [3]\n'
    )
    code, _, err = run("experiment", design, "--workers", "1", "--no-progress")
    assert code == 0, err
    record = json.loads((example / "results-plugged" / "experiment.json").read_text())
    assert all(c["methods"] == ["paper", "my_allocators.best_first"] for c in record["cells"])
    report = (example / "results-plugged" / "report.md").read_text()
    assert "my_allocators.best_first" in report


def test_an_installed_packages_entry_point_runs_a_campaign_with_its_version(tmp_path, monkeypatch):
    """A package on a temporary site folder (a dist-info with the entry point, as pip leaves it): its name is a
    method, its episodes run in worker processes started without that folder on their path."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "market_rules_alloc.py").write_text(
        "from fatigue_auction.allocators import los\n\ndef best(inst):\n    return los(inst)\n"
    )
    info = site / "market_rules-1.2.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: market-rules\nVersion: 1.2.3\n")
    (info / "entry_points.txt").write_text("[fatigue_auction.allocators]\nmarket_best = market_rules_alloc:best\n")
    (info / "RECORD").write_text("")
    monkeypatch.syspath_prepend(str(site))
    out = tmp_path / "out"
    try:
        code, _, err = run("run", *SHORT, "--cycles", "100", "--methods", "market_best", "--out", out, "--no-report")
    finally:
        plug.cache_clear()
    assert code == 0, err
    record = json.loads((out / "manifest.json").read_text())["allocators"]["market_best"]
    assert record["target"] == "market_rules_alloc:best"
    assert (record["distribution"], record["version"]) == ("market-rules", "1.2.3")
    rounds = pd.read_parquet(out / "rounds")
    assert set(rounds["method"]) == {"market_best"} and (rounds["welfare"] == rounds["value_los"]).all()
