"""``fatigue-auction gap``: the bundled examples, files, JSON schema, table, and user errors."""

import json

import numpy as np
import pytest

from fatigue_auction.allocators.cats import write_cats
from fatigue_auction.allocators.generators import random_instance
from fatigue_auction.validation.cli.cmd_gap import example_files
from fatigue_auction.validation.cli.main import main


def run_json(capsys, *argv):
    assert main(["gap", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_bundled_examples_are_found():
    names = [p.name for p in example_files()]
    assert "witness_paper_half.txt" in names and "cell_round.txt" in names


def test_no_files_solves_the_examples_and_pins_the_witnesses(capsys):
    out = run_json(capsys)
    by_name = {r["file"]: r for r in out["instances"]}
    assert len(by_name) == len(example_files())
    assert by_name["witness_paper_half.txt"]["allocators"]["paper"]["ratio"] == pytest.approx(0.505)
    assert by_name["witness_paper_1_over_k.txt"]["allocators"]["paper"]["ratio"] == pytest.approx(0.202)
    assert by_name["witness_los.txt"]["allocators"]["los"]["ratio"] == pytest.approx(0.452)
    for r in out["instances"]:
        assert set(r) == {
            "file",
            "tasks",
            "bids",
            "optimum",
            "status",
            "dual_bound",
            "lp_bound",
            "oracle_ms",
            "allocators",
        }
        assert r["status"] == "optimal" and r["lp_bound"] >= r["optimum"] - 1e-9
        assert set(r["allocators"]) == {"paper", "los", "local_search", "lp_greedy"}
        for a in r["allocators"].values():
            assert set(a) == {"value", "ratio", "ms"} and 0 < a["ratio"] <= 1 + 1e-12
            assert a["ratio"] == pytest.approx(a["value"] / r["optimum"])


def test_files_allocator_choice_and_cvxpy_agree(tmp_path, capsys):
    path = tmp_path / "r.txt"
    write_cats(random_instance(15, 60, np.random.default_rng(3)), path)
    highs = run_json(capsys, str(path), "--allocators", "paper")
    cvx = run_json(capsys, str(path), "--allocators", "paper", "--oracle", "cvxpy", "--time-limit", "30")
    (h,), (c,) = highs["instances"], cvx["instances"]
    assert h["file"] == str(path) and h["tasks"] == 15 and h["bids"] == 60
    assert list(h["allocators"]) == ["paper"]
    assert h["optimum"] == pytest.approx(c["optimum"])


def test_table_output(capsys):
    assert main(["gap", "--allocators", "paper,los"]) == 0
    text = capsys.readouterr().out
    assert "paper ratio" in text and "local_search" not in text.splitlines()[0]
    assert "witness_paper_half.txt" in text and "0.505" in text
    assert "not a guarantee" in text


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--allocators", "paper,best"], "--allocators: unknown allocator 'best'"),
        (["--time-limit", "-1"], "--time-limit must be a positive number"),
    ],
)
def test_bad_options_exit_2(capsys, argv, needle):
    assert main(["gap", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_malformed_file_exit_2_with_line(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("goods 2\nbids 1\n0 1.0 0 7 #\n")
    assert main(["gap", str(bad)]) == 2
    assert f"{bad}:3: good 7 out of range" in capsys.readouterr().err


def test_generate_solves_saves_and_regenerates(tmp_path, capsys):
    from fatigue_auction.allocators.cats import read_cats
    from fatigue_auction.validation.analysis.atlas import generate

    out = run_json(
        capsys,
        "--generate",
        "scheduling:20x60",
        "--generate",
        "matching:16x40",
        "--instances",
        "2",
        "--seed",
        "4",
        "--save",
        str(tmp_path),
    )
    files = [r["file"] for r in out["instances"]]
    assert [f.rsplit("/", 1)[1] for f in files] == [
        "scheduling-20x60-seed4-0.cats",
        "scheduling-20x60-seed4-1.cats",
        "matching-16x40-seed4-0.cats",
        "matching-16x40-seed4-1.cats",
    ]
    for r, (dist, goods, bids, i) in zip(
        out["instances"],
        [("scheduling", 20, 60, 0), ("scheduling", 20, 60, 1), ("matching", 16, 40, 0), ("matching", 16, 40, 1)],
        strict=True,
    ):
        saved, fresh = read_cats(r["file"]), generate(dist, goods, bids, i, 4).instance
        assert np.array_equal(saved.values, fresh.values) and np.array_equal(saved.xor_group, fresh.xor_group)
        assert r["tasks"] == goods and r["bids"] == bids and r["status"] == "optimal"
        assert set(r["allocators"]) == {"paper", "los", "local_search", "lp_greedy"}
        # Every allocator is feasible, so none exceeds the proven optimum.
        assert all(0 < a["ratio"] <= 1 + 1e-9 for a in r["allocators"].values())


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--generate", "lines:10x10"], "unknown distribution 'lines'"),
        (["--generate", "matching:10x10"], "multiple of the 4 airports"),
        (["--generate", "paths:20x40", "--instances", "0"], "--instances must be >= 1"),
    ],
)
def test_bad_generate_exit_2(capsys, argv, needle):
    assert main(["gap", *argv]) == 2
    assert needle in capsys.readouterr().err
