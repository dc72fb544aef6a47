"""The episode's tables: every column's name, Arrow type and meaning, written down once.

The episode log (:mod:`.episode_log`) keeps its columns in this order with these types, the campaign's
episode function types its Parquet files from it, and the README's table of columns is generated from it
(``python -m fatigue_auction.twin.tables``; a test checks that the README holds the current text). Times are
seconds of simulated time, distances metres, energies joules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

_F, _I, _S, _B = pa.float64(), pa.int32(), pa.string(), pa.bool_()
_LI, _LF = pa.list_(_I), pa.list_(_F)

# The parts of one master cycle whose wall-clock cost the timings table records.
TIMING_PARTS = ("fmu", "cell", "bidding", "allocator", "oracle", "allocator_crosscheck", "logging")
REGION = "<region>"  # stands for a body region in a column name (one column per region a task loads)


@dataclass(frozen=True)
class Column:
    name: str
    type: pa.DataType
    meaning: str

    def matches(self, name: str) -> bool:
        if REGION not in self.name:
            return name == self.name
        head, tail = self.name.split(REGION)
        return len(name) > len(head) + len(tail) and name.startswith(head) and name.endswith(tail)


@dataclass(frozen=True)
class Table:
    name: str
    row: str  # what one row is
    columns: tuple[Column, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The fixed columns' names in file order (a per-region column is not among them)."""
        return tuple(c.name for c in self.columns if REGION not in c.name)

    def column(self, name: str) -> Column:
        """The schema's column for ``name``; KeyError for a column the schema does not have."""
        for c in self.columns:
            if c.matches(name):
                return c
        raise KeyError(f"table '{self.name}' has no column '{name}' in twin/tables.py")


CYCLES = Table("cycles", "communication step", (
    Column("cycle", _I, "the step's index"),
    Column("t", _F, "end of the step"),
    Column("fatigue", _F, "the most tired human's fatigue"),
    Column("semaphore", pa.int8(), "its colour: 0 green, 1 orange, 2 red"),
    Column("robot_active", _B, "any robot moving or working"),
    Column("robots_active", pa.int16(), "robots moving or working"),
    Column("humans_working", pa.int16(), "humans working at a station"),
    Column("human_state", pa.int8(), "human 0: 0 idle, 1 walking, 2 working"),
    Column("speed_scale", _F, "robot speed scale that separation monitoring allowed"),
    Column("min_distance", _F, "exact minimum human-robot distance over the sub-steps; <= 0 is contact"),
    Column("protective_distance", _F, "ISO/TS 15066 protective separation distance S_p"),
    Column("cycle_class", pa.int8(), "0 safe, 1 throttled, 2 separation violation, 3 collision"),
    Column("closest_region", _S, "the human's body region closest to a robot"),
    Column("human_station", _S, "human 0's station: target while walking, station while working or idle there"),
    Column("robot_energy_j", _F, "robot energy drawn during the step"),
    Column("pending", pa.int16(), "tasks ready and not started"),
    Column("tasks_done", _I, "tasks finished so far"),
    Column("products_done", _I, "products finished so far"),
    Column("auction", _B, "an auction round with bids ran this step"),
    Column("n_bids", _I, "bids in this step's round"),
    Column(f"fatigue_{REGION}", _F, "fatigue per body region (the largest over humans)"),
))
ROUNDS = Table("rounds", "auction round", (
    Column("cycle", _I, "the step of the round"),
    Column("n_tasks", _I, "tasks in the instance"),
    Column("n_bids", _I, "bids in the instance"),
    Column("allocator", _S, "the method that allocated"),
    Column("welfare", _F, "the method's welfare"),
    Column("value_paper", _F, "the paper greedy's welfare on the same instance"),
    Column("value_los", _F, "LOS greedy's welfare"),
    Column("value_local_search", _F, "greedy + local search's welfare"),
    Column("optimum", _F, "the oracle's optimum (NaN when unchecked)"),
    Column("ratio", _F, "welfare / optimum"),
    Column("lp_bound", _F, "the LP relaxation's bound"),
    Column("dual_bound", _F, "the oracle's dual bound"),
    Column("status", _S, "optimal, time_limit or unchecked"),
    Column("certificate", _S, "how the optimum was proven: all bids, lp, enumeration, mip"),
    Column("task_ids", _LI, "the instance: workflow task id per task position"),
    Column("bid_agent", _LI, "agent index per bid"),
    Column("bid_ptr", _LI, "CSR offsets of each bid's tasks"),
    Column("bid_tasks", _LI, "task positions of the bids (CSR)"),
    Column("bid_values", _LF, "bid values"),
    Column("bid_durations", _LF, "capacity each bid uses (s): its duration; a lone task too long for an idle "
                                    "agent uses its whole capacity"),
    Column("capacities", _LF, "agent capacities (s)"),
))
DECISIONS = Table("decisions", "winning bid", (
    Column("cycle", _I, "the step of the round"),
    Column("agent", _S, "the winning agent (humans pseudonymised)"),
    Column("tasks", _S, "its task ids, comma-separated"),
    Column("bid", _F, "the bid"),
    *(Column(f"term_{t}", _F, f"the bid's {t} term") for t in
      ("value", "time", "energy", "proximity", "fatigue", "complexity")),
    Column("synergy", _F, "bundle bid minus its singleton bids (0 for one task; NaN if one was not offered)"),
))
TASKS = Table("tasks", "finished task", (
    Column("task", _I, "workflow task id"),
    Column("product", _I, "its product"),
    Column("type", _S, "task type"),
    Column("complexity", _I, "0, 1 or 2"),
    Column("agent", _S, "kind of agent that did it: human or robot"),
    Column("agent_id", _S, "the agent (humans pseudonymised)"),
    Column("ready_t", _F, "when it became ready"),
    Column("start_t", _F, "when work started"),
    Column("done_t", _F, "when it was done"),
))
TIMINGS = Table("timings", "communication step", (
    Column("cycle", _I, "the step's index"),
    *(Column(f"{part}_us", _F, f"wall-clock microseconds spent in {part.replace('_', ' ')}")
      for part in TIMING_PARTS),
))
ROUND_TIMINGS = Table("round_timings", "auction round", (
    Column("cycle", _I, "the step of the round"),
    Column("allocator_us", _F, "wall-clock microseconds of the method's own allocator"),
    Column("oracle_us", _F, "wall-clock microseconds of the oracle"),
))
TABLES: dict[str, Table] = {t.name: t for t in (CYCLES, ROUNDS, DECISIONS, TASKS, TIMINGS, ROUND_TIMINGS)}


def numpy_dtype(kind: pa.DataType) -> type | np.dtype:
    """The in-memory column type of an Arrow type: ``object`` for strings (Python str), else numpy's."""
    return object if pa.types.is_string(kind) else np.dtype(kind.to_pandas_dtype())


def markdown_table() -> str:
    """The README's table of the episode tables' columns."""
    lines = ["| table | one row per | column | type | meaning |", "|---|---|---|---|---|"]
    for table in TABLES.values():
        for i, c in enumerate(table.columns):
            first = (f"`{table.name}`", table.row) if i == 0 else ("", "")
            lines.append(f"| {first[0]} | {first[1]} | `{c.name}` | `{c.type}` | {c.meaning} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown_table(), end="")
