"""``fatigue-auction atlas``: rows, worst instances, report, flagged bounds, the co-simulation's rounds."""

import numpy as np
import pandas as pd
import pytest

from fatigue_auction.allocators.cats import read_cats
from fatigue_auction.validation.analysis.atlas import (
    ROW_COLUMNS,
    Atlas,
    cell_summary,
    generate,
    parse_size,
    published_comparison,
    run_atlas,
)
from fatigue_auction.validation.analysis.atlas_report import markdown
from fatigue_auction.validation.cli.main import main


@pytest.mark.slow  # ~6 s: eight solves and two figures
def test_atlas_command_writes_rows_worst_instances_and_report(tmp_path, capsys):
    argv = [
        "atlas",
        "--sizes",
        "16x40,20x60",
        "--distributions",
        "paths,matching",
        "--instances",
        "2",
        "--time-limit",
        "10",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert main(argv) == 0
    assert "8 instances" in capsys.readouterr().out
    rows = pd.read_parquet(tmp_path / "gap-atlas.parquet")
    assert len(rows) == 8 and set(ROW_COLUMNS) <= set(rows.columns)
    assert rows["certified"].all() and (rows["status"] == "optimal").all()
    for name in ("paper", "los", "local_search", "lp_greedy"):
        assert np.allclose(rows[f"ratio_{name}"], rows[f"value_{name}"] / rows["optimum"])
        assert (rows[f"ratio_{name}"] <= 1 + 1e-9).all()
    files = tmp_path / "gap-atlas_files"
    assert (files / "ratio_vs_size.png").stat().st_size > 0 and (files / "median_ratio.png").exists()
    # The worst instance of a cell is the row with its lowest ratio, and the saved file is that instance.
    cell = rows[(rows["distribution"] == "paths") & (rows["goods"] == 20)]
    ratios = cell[[f"ratio_{n}" for n in ("paper", "los", "local_search", "lp_greedy")]].min(axis=1)
    worst = int(cell.loc[ratios.idxmin(), "instance"])
    saved = read_cats(files / "worst_paths_20x60.cats")
    assert np.array_equal(saved.values, generate("paths", 20, 60, worst, 2026).instance.values)
    text = (tmp_path / "gap-atlas.md").read_text()
    assert "| paths | 20x60 | 2/2 |" in text and "**bound**" not in text.split("## Ratios")[1].split("## Share")[0]
    assert "No co-simulation campaign was given" in text
    assert (
        "`fatigue-auction atlas --sizes 16x40,20x60 --distributions paths,matching --instances 2 --time-limit 10 "
        f"--seed 2026 --out {tmp_path}`"
    ) in text


def test_unproven_instances_are_flagged_and_measured_against_the_bound():
    # A 1 ms limit on arbitrary 40x400 (HiGHS needs seconds): the optimum is not proven.
    atlas = run_atlas([(40, 400)], ["arbitrary"], instances=1, time_limit=1e-3)
    row = atlas.rows.iloc[0]
    assert row["status"] == "time_limit" and not row["certified"]
    assert row["reference"] == pytest.approx(min(row["dual_bound"], row["lp_bound"]))
    assert row["ratio_paper"] == pytest.approx(row["value_paper"] / row["reference"])
    text = markdown(atlas, "cmd", "machine", {("arbitrary", 40, 400): "w.cats"}, None, "")
    assert "| arbitrary | 40x400 | 0/1 **bound** |" in text
    assert published_comparison(atlas.rows).empty  # the published claim is checked on proven optima only


def test_summary_and_cell_rounds_in_the_report():
    rows = pd.DataFrame(
        {
            "distribution": ["paths"] * 4,
            "goods": [20] * 4,
            "bids": [60] * 4,
            "ratio_paper": [0.5, 0.7, 0.9, 1.0],
            "ms_paper": [1.0, 2.0, 3.0, 4.0],
            "certified": [True] * 4,
            "oracle_ms": [5.0] * 4,
            "status": ["optimal"] * 4,
        }
    )
    s = cell_summary(rows, ["paper"]).iloc[0]
    assert s["median"] == pytest.approx(0.8) and s["min"] == 0.5 and s["share_bound"] == 0.75
    assert s["p10"] == pytest.approx(np.percentile([0.5, 0.7, 0.9, 1.0], 10)) and s["ms"] == 2.5
    cell = pd.DataFrame(
        {
            "n_tasks": [2, 5],
            "n_bids": [3, 9],
            "ratio_paper": [1.0, 0.6],
            "ratio_los": [1.0, 0.8],
            "ratio_local_search": [1.0, 1.0],
        }
    )
    text = markdown(Atlas(rows, ["paper"], [(20, 60)], 4, 1.0, 0, 1.0), "cmd", "m", {}, cell, "campaign X")
    assert "the 2 checked auction rounds of campaign X" in text
    assert "2-5 tasks, 3-9 bids" in text
    assert "| paper greedy (b/\\|S\\|) | 2 | 0.800 | 0.640 | 0.600 | 0.500 |" in text


@pytest.mark.parametrize("text, expected", [("100x1000", (100, 1000)), ("20X100", (20, 100))])
def test_parse_size(text, expected):
    assert parse_size(text) == expected


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--sizes", "100"], "--sizes: expected GOODSxBIDS"),
        (["--distributions", "lines"], "--distributions: unknown lines"),
        (["--sizes", "22x40"], "matching needs goods divisible"),
        (["--time-limit", "0"], "--time-limit must be a positive number"),
    ],
)
def test_bad_options_exit_2(capsys, argv, needle):
    assert main(["atlas", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_campaign_source_names_the_command_from_the_manifest(tmp_path):
    import json

    from fatigue_auction.validation.analysis.atlas import campaign_source
    from fatigue_auction.validation.campaign.results import MANIFEST_FILE

    (tmp_path / MANIFEST_FILE).write_text(
        json.dumps(
            {
                "command": ["/venv/bin/fatigue-auction", "run", "--episodes", "2", "--methods", "paper"],
                "methods": ["paper"],
                "episodes": [{"method": "paper", "episode": 0}, {"method": "paper", "episode": 1}],
            }
        )
    )
    assert campaign_source(tmp_path) == (
        "the campaign `fatigue-auction run --episodes 2 --methods paper` (2 episodes, methods paper)"
    )
