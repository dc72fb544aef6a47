"""How an episode's tables are stored: the Arrow types and Parquet encodings of twin/tables.py are what the files
hold, a file read back is the table that was written, and the summary recomputed from the files is exact."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from fatigue_auction.twin import tables as schema
from fatigue_auction.twin.episode_config import EpisodeConfig
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import WorkflowConfig
from fatigue_auction.validation.analysis.metrics import episode_metrics
from fatigue_auction.validation.campaign import results
from fatigue_auction.validation.campaign.compact import COMPACT_ONLY
from fatigue_auction.validation.campaign.episode import _table, as_stored, episode_config, run_episode
from fatigue_auction.validation.campaign.results import (
    EpisodeSpec,
    ResultsError,
    ResultsWriter,
    read_episodes,
    table_path,
)

# The shield on, with a threshold the human reaches within the episode: every table has rows.
SCENARIO = load_scenario().with_overrides({"shield.threshold": 0.22, "shield.margin": 0.005})
KEY = bytes(range(32))
SPEC = EpisodeSpec("paper+shield", 0, 5, episode_config(SCENARIO, {"cycles": 400, "oracle": "highs"}, KEY))
# What each encoding of twin/tables.py leaves in a column chunk's footer (RLE: the levels).
FOOTER = {
    "dictionary": {"PLAIN", "RLE", "RLE_DICTIONARY"},
    "plain": {"PLAIN", "RLE"},
    "byte_stream_split": {"BYTE_STREAM_SPLIT", "RLE"},
    "delta": {"DELTA_BINARY_PACKED", "RLE"},
}
PHYSICAL = {
    pa.float32(): "FLOAT",
    pa.float64(): "DOUBLE",
    pa.int32(): "INT32",
    pa.int16(): "INT32",
    pa.int8(): "INT32",
    pa.string(): "BYTE_ARRAY",
    pa.bool_(): "BOOLEAN",
}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("storage")
    output = run_episode(SPEC)
    with ResultsWriter(out) as writer:
        writer.write_episode(SPEC, output)
    return out, output


def _leaf(kind: pa.DataType) -> pa.DataType:
    return kind.value_type if pa.types.is_list(kind) else kind


def test_files_hold_the_schema_types_and_encodings(written):
    out, output = written
    assert set(output.tables) == set(schema.TABLES) - set(COMPACT_ONLY)  # the full form: every table of the log
    for name, table in schema.TABLES.items():
        if name in COMPACT_ONLY:
            continue
        path = table_path(out, name, SPEC)
        stored = pq.read_schema(path)
        assert stored.names == output.tables[name].column_names and all(not f.metadata for f in stored)
        meta = pq.ParquetFile(path).metadata
        assert meta.num_rows > 0, name
        for i in range(meta.num_columns):
            chunk = meta.row_group(0).column(i)
            column = table.column(chunk.path_in_schema.split(".")[0])  # (a list's leaf: name.list.element)
            assert chunk.physical_type == PHYSICAL[_leaf(column.type)], (name, chunk.path_in_schema)
            assert set(chunk.encodings) == FOOTER[column.encoding], (name, chunk.path_in_schema, chunk.encodings)
            assert chunk.compression == "ZSTD"
        for f in stored:
            assert f.type == table.column(f.name).type, (name, f.name)
    cycles = pq.read_schema(table_path(out, "cycles", SPEC))
    fatigue = [f for f in cycles if f.name.startswith("fatigue")]
    assert len(fatigue) > 1 and all(f.type == pa.float32() for f in fatigue)  # the total and the regions
    assert cycles.field("t").type == pa.float64()


def _same(a: pa.ChunkedArray | pa.Array, b: pa.ChunkedArray | pa.Array, where: str) -> None:
    """Equal values and types, NaN equal to NaN, floats bit for bit."""
    a = a.combine_chunks() if isinstance(a, pa.ChunkedArray) else a
    b = b.combine_chunks() if isinstance(b, pa.ChunkedArray) else b
    assert a.type == b.type and len(a) == len(b), where
    if pa.types.is_list(a.type):
        assert a.offsets.equals(b.offsets), where
        _same(a.flatten(), b.flatten(), where)
    elif pa.types.is_floating(a.type):
        np.testing.assert_array_equal(a.to_numpy(zero_copy_only=False), b.to_numpy(zero_copy_only=False), where)
    else:
        assert a.equals(b), where


def test_a_file_read_back_is_the_table_written(written):
    out, output = written
    for name, table in output.tables.items():
        back = pq.read_table(table_path(out, name, SPEC))
        assert back.column_names == table.column_names
        for column in table.column_names:
            _same(back[column], table[column], f"{name}.{column}")


def test_the_summary_recomputed_from_the_files_is_exact(written):
    out, _ = written
    read = {name: pq.read_table(table_path(out, name, SPEC)) for name in ("cycles", "tasks", "rounds", "proposals")}
    cycles = {c: read["cycles"][c].to_numpy() for c in read["cycles"].column_names}
    tasks = read["tasks"].to_pydict()
    rounds = {c: read["rounds"][c].to_pylist() for c in ("cycle", "ratio")}
    proposals = read["proposals"].to_pydict()
    agents = SCENARIO.data["agents"]
    warmup = SCENARIO.section("episode", EpisodeConfig).warmup_s
    warmup = WorkflowConfig.from_scenario(SCENARIO).flow_time_s() if warmup == "auto" else warmup
    again = episode_metrics(
        cycles,
        tasks,
        rounds,
        0.1,
        float(SCENARIO.data["sustainability"]["grid_kg_co2_per_kwh"]),
        agents["robots"],
        agents["humans"],
        warmup,
        proposals,
    )
    summary = read_episodes(out).iloc[0]
    assert again["interventions"] > 0  # the shield's figures are among those recomputed
    assert set(again) <= set(summary.index)
    for key, value in again.items():
        same = value == summary[key] or (isinstance(value, float) and math.isnan(value) and math.isnan(summary[key]))
        assert same, (key, value, summary[key])
    # the fatigue metrics come from the float32 values: the file's, not the log's float64 ones
    fatigue = cycles["fatigue"]
    assert fatigue.dtype == np.float32 and summary["mean_fatigue"] == float(np.asarray(fatigue, float).mean())
    assert summary["final_fatigue"] == float(fatigue[-1])


def test_float_columns_are_rounded_to_their_stored_type_once():
    logged = {
        "cycle": np.arange(3, dtype=np.int32),
        "t": np.array([0.1, 0.2, 0.30000000000000004]),
        "fatigue": np.array([0.2, 0.2 + 1e-9, 1 / 3]),
        "fatigue_grip": np.array([math.nan, 0.5, 0.1]),
    }
    stored = as_stored("cycles", logged)
    assert stored["t"] is logged["t"] and stored["cycle"] is logged["cycle"]  # float64 and ints: as logged
    assert stored["fatigue"].dtype == np.float64
    np.testing.assert_array_equal(stored["fatigue"], logged["fatigue"].astype(np.float32))
    assert stored["fatigue"][0] == stored["fatigue"][1] != 0.2  # below float32's resolution: one stored value
    table = _table("cycles", stored)
    np.testing.assert_array_equal(table["fatigue_grip"].to_numpy(), stored["fatigue_grip"])  # NaN kept
    assert _table("cycles", logged)["fatigue"].equals(table["fatigue"])  # rounding twice changes nothing
    assert abs(stored["fatigue"][2] - 1 / 3) < 6e-8


def test_each_field_names_its_encoding_and_the_writer_honours_it(tmp_path):
    assert set(results._ENCODINGS) == set(schema.ENCODINGS)
    table = _table(
        "rounds",
        {
            "cycle": np.arange(4, dtype=np.int32),
            "welfare": np.linspace(0, 1, 4),
            "bid_values": [np.array([1.0, 2.0])] * 4,
            "status": ["optimal"] * 4,
        },
    )
    assert {f.name: f.metadata[results.ENCODING_KEY] for f in table.schema} == {
        "cycle": b"delta",
        "welfare": b"byte_stream_split",
        "bid_values": b"byte_stream_split",
        "status": b"dictionary",
    }
    assert results.column_options(table.schema) == {
        "use_dictionary": ["status"],
        "column_encoding": {
            "cycle": "DELTA_BINARY_PACKED",
            "welfare": "BYTE_STREAM_SPLIT",
            "bid_values.list.element": "BYTE_STREAM_SPLIT",
        },
    }
    results.write_parquet(table, tmp_path / "a.parquet")
    results.write_parquet(pa.concat_tables([table.slice(0, 1), table.slice(1)]), tmp_path / "b.parquet")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()  # deterministic
    with pytest.raises(ResultsError, match="column 'x': unknown Parquet encoding 'rle'"):
        results.column_options(pa.schema([pa.field("x", pa.int32(), metadata={results.ENCODING_KEY: b"rle"})]))
    with pytest.raises(ResultsError, match="encoding 'delta' does not fit its type double"):
        results.column_options(pa.schema([pa.field("x", pa.float64(), metadata={results.ENCODING_KEY: b"delta"})]))
    with pytest.raises(ValueError, match="column 'x': encoding 'zip'"):
        schema.Column("x", pa.int32(), "a column", "zip")
