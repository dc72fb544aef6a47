"""One source for each table's columns: the log, the Parquet files and the README agree with twin/tables.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from fatigue_auction.twin.episode_log import CYCLE_COLUMNS, EpisodeLog
from fatigue_auction.twin.tables import CYCLES, TABLES, TIMING_PARTS, markdown_table
from fatigue_auction.validation.campaign.episode import _table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_holds_the_generated_table_of_columns():
    if not README.is_file():
        pytest.skip("not run from a checkout")
    assert markdown_table() in README.read_text(), "README: regenerate with python -m fatigue_auction.twin.tables"


def test_markdown_table_lists_every_column_with_its_type():
    text = markdown_table()
    assert "| `rounds` | auction round | `cycle` | `int32` | the step of the round |" in text
    assert "|  |  | `bid_tasks` | `list<item: int32>` | task positions of the bids (CSR) |" in text
    rows = text.splitlines()[2:]
    assert len(rows) == sum(len(t.columns) for t in TABLES.values())


def test_the_log_keeps_the_schema_columns_in_order():
    log = EpisodeLog(2)
    assert ["cycle", *CYCLE_COLUMNS] == list(CYCLES.names)
    assert CYCLE_COLUMNS["semaphore"] == np.int8 and CYCLE_COLUMNS["closest_region"] is object
    assert list(log.rounds) == list(TABLES["rounds"].names)
    assert list(log.decision_rows) == list(TABLES["decisions"].names)
    assert list(log.task_rows) == list(TABLES["tasks"].names)
    assert list(log.round_timings) == list(TABLES["round_timings"].names)
    assert [f"{p}_us" for p in TIMING_PARTS] == list(TABLES["timings"].names[1:])
    assert list(log.columns) == list(CYCLES.names)


def test_parquet_types_come_from_the_schema():
    empty = _table("rounds", {name: [] for name in TABLES["rounds"].names})
    assert empty.schema == pa.schema([(c.name, c.type) for c in TABLES["rounds"].columns])
    cycles = _table("cycles", {"cycle": np.arange(2, dtype=np.int32), "fatigue_grip": np.array([0.1, 0.2])})
    assert cycles.schema.field("fatigue_grip").type == pa.float32()  # fatigue is stored as float32
    with pytest.raises(KeyError, match="no column 'fatigue_'"):  # a region's name is never empty
        _table("cycles", {"fatigue_": [0.1]})
    with pytest.raises(KeyError, match="table 'tasks' has no column 'colour'"):
        _table("tasks", {"colour": ["red"]})
