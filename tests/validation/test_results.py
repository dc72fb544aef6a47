"""The results layout: atomic episodes, reproducible bytes, readers that survive damaged files."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from fatigue_auction.validation.campaign import results
from fatigue_auction.validation.campaign.results import (
    EpisodeOutput,
    EpisodeSpec,
    Failure,
    Manifest,
    ResultsError,
    ResultsWarning,
    ResultsWriter,
    read_episodes,
    read_table,
)


def output(episode: int, n: int = 5, **summary) -> EpisodeOutput:
    cycles = pa.table({"cycle": np.arange(n), "fatigue": np.linspace(0, 1, n) + episode})
    return EpisodeOutput(
        {"cycles": cycles, "timings": pa.table({"oracle_s": [0.1 * episode]})},
        {"cycles": n, "mean_fatigue": float(cycles["fatigue"].to_numpy().mean()), **summary},
    )


def write(out, specs_and_outputs):
    with ResultsWriter(out) as writer:
        for spec, out_ in specs_and_outputs:
            writer.write_episode(spec, out_)
        writer.write_episodes()


def test_round_trip_with_partition_columns(tmp_path):
    write(
        tmp_path,
        [
            (EpisodeSpec("paper", 1, 11), output(1)),
            (EpisodeSpec("baseline", 0, 10), output(0, 3)),
            (EpisodeSpec("paper", 0, 10), output(0)),
        ],
    )
    cycles = read_table(tmp_path, "cycles")
    assert list(cycles.columns) == ["method", "episode", "cycle", "fatigue"]
    assert cycles[["method", "episode"]].drop_duplicates().values.tolist() == [
        ["baseline", 0],
        ["paper", 0],
        ["paper", 1],
    ]
    assert cycles["episode"].dtype == np.int32 and len(cycles) == 3 + 5 + 5
    paper1 = cycles[(cycles["method"] == "paper") & (cycles["episode"] == 1)]
    np.testing.assert_array_equal(paper1["fatigue"], np.linspace(0, 1, 5) + 1)
    assert read_table(tmp_path, "cycles", methods=["baseline"])["method"].unique().tolist() == ["baseline"]
    assert list(read_table(tmp_path, "cycles", columns=["fatigue"]).columns) == ["method", "episode", "fatigue"]
    with pytest.raises(ResultsError, match="no column 'energy'"):
        read_table(tmp_path, "cycles", columns=["energy"])
    assert results.list_tables(tmp_path) == ["cycles", "timings"]
    with pytest.raises(ResultsError, match=r"no table 'cycle' \(tables: cycles, timings\)"):
        read_table(tmp_path, "cycle")

    episodes = read_episodes(tmp_path)
    assert episodes[["method", "episode", "seed", "cycles"]].values.tolist() == [
        ["baseline", 0, 10, 3],
        ["paper", 0, 10, 5],
        ["paper", 1, 11, 5],
    ]
    # episodes.parquet is the same table as the one read from the summaries
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "episodes.parquet"), episodes)


def test_same_table_same_bytes_whatever_its_chunks_or_metadata(tmp_path):
    frame = pd.DataFrame(
        {"x": np.arange(3000, dtype=np.int64), "y": np.sin(np.arange(3000.0)), "s": ["green", "red", "yellow"] * 1000}
    )
    plain = pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(None)
    chunked = pa.concat_tables([plain.slice(0, 1000), plain.slice(1000, 1500), plain.slice(2500)])
    with_pandas_metadata = pa.Table.from_pandas(frame, preserve_index=False)
    assert chunked.column("x").num_chunks == 3 and b"pandas" in with_pandas_metadata.schema.metadata
    written = []
    for i, table in enumerate([plain, chunked, with_pandas_metadata]):
        results.write_parquet(table, tmp_path / f"{i}.parquet")
        written.append((tmp_path / f"{i}.parquet").read_bytes())
    assert written[0] == written[1] == written[2]
    meta = pq.read_metadata(tmp_path / "0.parquet")
    assert set(meta.metadata) == {b"ARROW:schema"}  # nothing time- or host-dependent
    assert meta.created_by == f"parquet-cpp-arrow version {pa.__version__}" and meta.num_row_groups == 1


def test_two_directories_same_episodes_same_bytes(tmp_path):
    episodes = [(EpisodeSpec("paper", e, 100 + e), output(e)) for e in range(3)]
    write(tmp_path / "a", episodes)
    write(tmp_path / "b", episodes[::-1])  # written in another order

    def files(d: Path) -> dict[Path, bytes]:
        return {p.relative_to(d): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file() and p.name != ".lock"}

    assert files(tmp_path / "a") == files(tmp_path / "b") and len(files(tmp_path / "a")) == 10


def test_leftovers_of_a_crashed_writer_are_invisible_and_cleared(tmp_path):
    write(tmp_path, [(EpisodeSpec("paper", 0, 1), output(0))])
    # A writer that died mid-commit: a staging dir, a table file without its summary, a stale failure.
    (tmp_path / ".staging" / "paper.00001.x").mkdir(parents=True)
    (tmp_path / ".staging" / "paper.00001.x" / "cycles.parquet").write_bytes(b"half a file")
    orphan = results.table_path(tmp_path, "cycles", ("paper", 1))
    orphan.parent.mkdir(parents=True)
    results.write_parquet(output(1).tables["cycles"], orphan)
    stale = results.failure_path(tmp_path, ("paper", 0))
    stale.parent.mkdir(parents=True)
    stale.write_text(json.dumps(Failure("paper", 0, 1, "exception", "old").__dict__))

    assert read_table(tmp_path, "cycles")["episode"].unique().tolist() == [0]  # the orphan is not read
    assert read_episodes(tmp_path)["episode"].tolist() == [0] and results.read_failures(tmp_path) == []
    with ResultsWriter(tmp_path) as writer:
        assert set(writer.committed()) == {("paper", 0)}
        assert not orphan.exists() and not orphan.parent.exists() and not stale.exists()
        assert list((tmp_path / ".staging").iterdir()) == []
        writer.write_episode(EpisodeSpec("paper", 1, 2), output(1))
    assert read_table(tmp_path, "cycles")["episode"].unique().tolist() == [0, 1]


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test (Ctrl-C raises KeyboardInterrupt), whatever this process started
    with: a non-interactive shell starts its background jobs with SIGINT ignored, and Python then installs none."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_during_a_commit_waits_for_its_end(tmp_path, monkeypatch, python_sigint, signum):
    from fatigue_auction.validation.campaign.engine import _sigterm_stops_cleanly

    moves = []
    real_replace = os.replace

    def replace_then_signal(src, dst):
        if not moves:
            os.kill(os.getpid(), signum)
        moves.append(dst)
        real_replace(src, dst)

    monkeypatch.setattr(results.os, "replace", replace_then_signal)
    # SIGTERM as a campaign's driver handles it (run_campaign installs the handler around its writer).
    with _sigterm_stops_cleanly(), ResultsWriter(tmp_path) as writer, pytest.raises(KeyboardInterrupt):
        writer.write_episode(EpisodeSpec("paper", 0, 1), output(0))
    assert len(moves) == 3  # cycles, timings, then the summary: all of them before the interrupt
    assert len(read_table(tmp_path, "cycles")) == 5
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_damaged_or_missing_files_are_named_and_skipped(tmp_path):
    write(tmp_path, [(EpisodeSpec("paper", e, e), output(e, n=2000)) for e in range(4)])
    truncated = results.table_path(tmp_path, "cycles", ("paper", 1))
    truncated.write_bytes(truncated.read_bytes()[:-100])
    flipped = results.table_path(tmp_path, "cycles", ("paper", 2))  # footer intact, a data page damaged
    data = bytearray(flipped.read_bytes())
    for i in range(40, 200):
        data[i] ^= 0x5A
    flipped.write_bytes(bytes(data))
    missing = results.table_path(tmp_path, "cycles", ("paper", 3))
    missing.unlink()

    with pytest.warns(ResultsWarning) as caught:
        cycles = read_table(tmp_path, "cycles")
    messages = " ".join(str(w.message) for w in caught)
    for path in (truncated, flipped, missing):
        assert str(path) in messages
    assert "file missing" in messages
    assert cycles["episode"].unique().tolist() == [0] and len(cycles) == 2000
    assert sorted(cycles.attrs["skipped"]) == sorted(map(str, (truncated, flipped, missing)))
    assert len(read_table(tmp_path, "timings")) == 4  # the other table is unaffected


def test_tables_whose_columns_differ_between_episodes_are_unified(tmp_path):
    extra = output(1)
    cycles = extra.tables["cycles"].append_column("energy", pa.array([1.0] * 5))
    write(
        tmp_path,
        [
            (EpisodeSpec("exact", 0, 0), output(0)),
            (EpisodeSpec("exact", 1, 1), EpisodeOutput({"cycles": cycles}, {"cycles": 5})),
        ],
    )
    frame = read_table(tmp_path, "cycles")
    assert frame["energy"].isna().sum() == 5 and frame["energy"].sum() == 5.0
    assert len(read_table(tmp_path, "timings")) == 1  # episode 1 wrote no timings: not "missing"


def test_a_shielded_method_s_episodes_are_stored_and_read_back(tmp_path):
    spec = EpisodeSpec("paper+shield", 0, 1)  # the method's '+shield' suffix (twin/shield.py)
    with ResultsWriter(tmp_path) as writer:
        writer.write_episode(spec, output(0))
        writer.write_episodes()
    assert read_episodes(tmp_path)["method"].tolist() == ["paper+shield"]
    assert set(read_table(tmp_path, "cycles")["method"]) == {"paper+shield"}


def test_bad_outputs_are_refused_with_the_part_named(tmp_path):
    spec = EpisodeSpec("paper", 0, 1)
    cases = [
        (EpisodeOutput({"Cycles": pa.table({"x": [1]})}, {}), "table name 'Cycles'"),
        (EpisodeOutput({"summaries": pa.table({"x": [1]})}, {}), "table name 'summaries'"),
        (EpisodeOutput({"cycles": pd.DataFrame({"x": [1]})}, {}), "'cycles' is a DataFrame"),
        (EpisodeOutput({"cycles": pa.table({"method": ["a"]})}, {}), "reserved column 'method'"),
        (EpisodeOutput({}, {"fatigue": [1.0]}), r"summary\['fatigue'\]: \[1.0\] is not a number"),
        (EpisodeOutput({}, {"seed": 1}), "summary key 'seed' is reserved"),
        ({"cycles": 1}, "returned dict, not EpisodeOutput"),
    ]
    with ResultsWriter(tmp_path) as writer:
        for bad, message in cases:
            with pytest.raises(ResultsError, match=message):
                writer.write_episode(spec, bad)
        for bad_spec, message in [
            (EpisodeSpec("pa per", 0, 1), "method 'pa per'"),
            (EpisodeSpec("paper", 100_000, 1), "episode 100000"),
            (EpisodeSpec("paper", 0, -1), "seed -1"),
        ]:
            with pytest.raises(ResultsError, match=message):
                writer.write_episode(bad_spec, output(0))
        writer.write_episode(spec, output(0))
        with pytest.raises(ResultsError, match="already written"):
            writer.write_episode(spec, output(0))
    assert list((tmp_path / "summaries").rglob("*.json")) == [results.summary_path(tmp_path, spec)]


def test_numpy_summary_values_become_plain_and_gaps_become_null(tmp_path):
    write(
        tmp_path,
        [
            (EpisodeSpec("los", 0, 1), output(0, products=np.int64(3), share=np.float32(0.5))),
            (EpisodeSpec("los", 1, 2), output(1, label="x")),
        ],
    )
    episodes = read_episodes(tmp_path)
    assert episodes["products"].tolist()[0] == 3 and pd.isna(episodes["products"].tolist()[1])
    assert episodes["share"].tolist()[0] == 0.5 and episodes["label"].isna().tolist() == [True, False]
    record = json.loads(results.summary_path(tmp_path, ("los", 0)).read_text())
    assert record["summary"]["products"] == 3 and record["tables"] == ["cycles", "timings"]


def test_a_metric_that_changes_kind_is_named(tmp_path):
    write(tmp_path, [(EpisodeSpec("los", 0, 1), output(0, status="optimal"))])
    with pytest.raises(ResultsError, match="summary metric 'status'"):
        write(tmp_path, [(EpisodeSpec("los", 1, 1), output(1, status=1.5))])


def test_failures_are_recorded_and_cleared_by_a_success(tmp_path):
    spec = EpisodeSpec("paper", 4, 9)
    with ResultsWriter(tmp_path) as writer:
        writer.write_failure(Failure.of(spec, "exception", "ValueError: bad FMU", "Traceback ..."))
        [failure] = results.read_failures(tmp_path)
        assert failure == Failure("paper", 4, 9, "exception", "ValueError: bad FMU", "Traceback ...")
        assert results.failure_path(tmp_path, spec).name == "episode=00004.json"
        writer.write_episode(spec, output(4))
        assert results.read_failures(tmp_path) == [] and not results.failure_path(tmp_path, spec).exists()


def test_manifest_merges_a_resumed_campaign_and_refuses_another(tmp_path):
    manifest = Manifest(
        scenario={"cell": {"takt_s": 30.0}},
        options={"cycles": 2500},
        fmu_hashes={"3ccr.fmu": "ab12"},
        command=["fatigue-auction", "run"],
    )
    with ResultsWriter(tmp_path) as writer:
        writer.write_manifest(manifest, [EpisodeSpec("paper", 0, 5)])
        record = writer.write_manifest(manifest, [EpisodeSpec("paper", 1, 6), EpisodeSpec("baseline", 0, 5)])
        assert record["methods"] == ["baseline", "paper"]
        assert [(e["method"], e["episode"], e["seed"]) for e in record["episodes"]] == [
            ("baseline", 0, 5),
            ("paper", 0, 5),
            ("paper", 1, 6),
        ]
        assert record["fmu_hashes"] == {"3ccr.fmu": "ab12"} and record["packages"]["numpy"] == np.__version__
        with pytest.raises(ResultsError, match="episode paper/1 has seed 6 here, 7 in this run"):
            writer.write_manifest(manifest, [EpisodeSpec("paper", 1, 7)])
        other = Manifest(scenario=manifest.scenario, options={"cycles": 100}, fmu_hashes=manifest.fmu_hashes)
        with pytest.raises(ResultsError, match=r"'options\.cycles' \(2500 there, 100 now\)"):
            writer.write_manifest(other, [])
    assert results.read_manifest(tmp_path) == record


def test_one_writer_per_directory(tmp_path):
    with ResultsWriter(tmp_path), pytest.raises(ResultsError, match="another campaign is writing here"):
        ResultsWriter(tmp_path).__enter__()
    with ResultsWriter(tmp_path):  # released on exit
        pass


def test_reading_an_empty_directory(tmp_path):
    assert read_table(tmp_path, "cycles").empty and read_episodes(tmp_path).empty
    with pytest.raises(ResultsError, match="no manifest"):
        results.read_manifest(tmp_path)
