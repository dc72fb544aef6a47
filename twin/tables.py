"""The episode's tables: every column's name, Arrow type and meaning, written down once.

The episode log (:mod:`.episode_log`) keeps its columns in this order with these types, the campaign's
episode function types its Parquet files from it, and the README's table of columns is generated from it
(``python -m fatigue_auction.twin.tables``; a test checks that the README holds the current text). Times are
seconds of simulated time, distances metres, energies joules.

Each column also names its Parquet encoding (``Column.encoding``, one of :data:`ENCODINGS`), picked by measuring
the bytes of 8-hour episodes (``bench/log_size.py``): dictionary + RLE for columns that repeat values (states,
strings, the robot's values across still steps), delta for counters and indices, byte-stream-split for floats that
change every step. The fatigue columns are stored as float32 (a resolution of 6e-8 or finer on values in [0, 1]);
the episode summary is computed from the stored values, so the files reproduce it exactly. Wall-clock
microseconds are float32 too. Everything else is stored exactly as logged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

_F, _I, _S, _B = pa.float64(), pa.int32(), pa.string(), pa.bool_()
_F32 = pa.float32()  # fatigue and wall-clock microseconds: see the module docstring
_LI, _LF = pa.list_(_I), pa.list_(_F)

# The parts of one master cycle whose wall-clock cost the timings table records.
TIMING_PARTS = ("fmu", "cell", "bidding", "allocator", "oracle", "allocator_crosscheck", "logging")
REGION = "<region>"  # stands for a body region in a column name (one column per region a task loads)
HUMAN = "<k>"  # stands for a human's number in a column name (one column per human, in cells of several)
PLACEHOLDERS = (REGION, HUMAN)
# Parquet encodings a column may ask for: dictionary (+ RLE of its indices; Parquet's fallback to plain when the
# dictionary outgrows its page), plain, byte-stream-split (floats; zstd then compresses each byte plane),
# delta (DELTA_BINARY_PACKED, integers). The results writer turns them into the writer's options.
ENCODINGS = ("dictionary", "plain", "byte_stream_split", "delta")
_DICT, _PLAIN, _BSS, _DELTA = ENCODINGS


@dataclass(frozen=True)
class Column:
    name: str
    type: pa.DataType
    meaning: str
    encoding: str = _DICT  # the Parquet encoding, one of ENCODINGS

    def __post_init__(self) -> None:
        if self.encoding not in ENCODINGS:
            raise ValueError(f"column '{self.name}': encoding {self.encoding!r} is not one of {ENCODINGS}")

    @property
    def placeholder(self) -> str | None:
        """The placeholder in the name of a column that stands for several (one per region or human)."""
        return next((p for p in PLACEHOLDERS if p in self.name), None)

    def matches(self, name: str) -> bool:
        if self.placeholder is None:
            return name == self.name
        head, tail = self.name.split(self.placeholder)
        middle = name[len(head) : len(name) - len(tail)]
        if self.placeholder == HUMAN and not middle.isdigit():
            return False
        return len(name) > len(head) + len(tail) and name.startswith(head) and name.endswith(tail)


@dataclass(frozen=True)
class Table:
    name: str
    row: str  # what one row is
    columns: tuple[Column, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The fixed columns' names in file order (a per-region or per-human column is not among them)."""
        return tuple(c.name for c in self.columns if c.placeholder is None)

    def column(self, name: str) -> Column:
        """The schema's column for ``name``; KeyError for a column the schema does not have."""
        for c in self.columns:
            if c.matches(name):
                return c
        raise KeyError(f"table '{self.name}' has no column '{name}' in twin/tables.py")


CYCLES = Table(
    "cycles",
    "communication step",
    (
        Column("cycle", _I, "the step's index", _DELTA),
        Column("t", _F, "end of the step", _BSS),
        Column("fatigue", _F32, "the most tired human's fatigue (float32: steps <= 6e-8 in [0, 1])", _BSS),
        Column("semaphore", pa.int8(), "its colour: 0 green, 1 orange, 2 red"),
        Column("robot_active", _B, "any robot moving or working", _PLAIN),  # (bit-packed: no dictionary for bools)
        Column("robots_active", pa.int16(), "robots moving or working"),
        Column("humans_working", pa.int16(), "humans working at a station"),
        Column("human_state", pa.int8(), "human 0: 0 idle, 1 walking, 2 working"),
        Column("speed_scale", _F, "robot speed scale that separation monitoring allowed"),
        Column("min_distance", _F, "exact minimum human-robot distance over the sub-steps; <= 0 is contact"),
        Column("protective_distance", _F, "ISO/TS 15066 protective separation distance S_p"),
        Column(
            "cycle_class", pa.int8(), "0 safe, 1 throttled, 2 separation violation, 3 collision, 4 intended contact"
        ),
        Column("closest_region", _S, "the human's body region closest to a robot"),
        Column("human_station", _S, "human 0's station: target while walking, station while working or idle there"),
        Column("robot_energy_j", _F, "robot energy drawn during the step"),
        Column("pending", pa.int16(), "tasks ready and not started"),
        Column("tasks_done", _I, "tasks finished so far", _DELTA),
        Column("products_done", _I, "products finished so far", _DELTA),
        Column("auction", _B, "an auction round with bids ran this step", _PLAIN),
        Column("n_bids", _I, "bids in this step's round"),
        Column(
            "ssm_distance",
            _F,
            "the smallest distance of a robot-human pair under speed and separation monitoring (inf: none)",
        ),
        Column(
            "pfl_distance",
            _F,
            "the smallest distance of a robot to its joint task's partner in power and force limiting (inf: none)",
        ),
        Column("pfl_speed", _F, "that robot's speed bound in the step, m/s (0: no PFL pair)"),
        Column("pfl_v_max", _F, "that robot's PFL speed cap, m/s (inf: no PFL pair)"),
        Column(f"fatigue_{REGION}", _F32, "fatigue per body region (the largest over humans; float32)", _BSS),
        Column(f"human{HUMAN}_fatigue", _F32, "human k's fatigue, in cells of several humans (float32)", _BSS),
    ),
)
ROUNDS = Table(
    "rounds",
    "auction round",
    (
        Column("cycle", _I, "the step of the round", _DELTA),
        Column("n_tasks", _I, "tasks in the instance"),
        Column("n_bids", _I, "bids in the instance"),
        Column("allocator", _S, "the method that allocated"),
        Column("welfare", _F, "the method's welfare", _BSS),
        Column("value_paper", _F, "the paper greedy's welfare on the same instance", _BSS),
        Column("value_los", _F, "LOS greedy's welfare", _BSS),
        Column("value_local_search", _F, "greedy + local search's welfare", _BSS),
        Column("optimum", _F, "the oracle's optimum (NaN when unchecked)"),
        Column("ratio", _F, "welfare / optimum"),
        Column("lp_bound", _F, "the LP relaxation's bound"),
        Column("dual_bound", _F, "the oracle's dual bound"),
        Column("status", _S, "optimal, time_limit or unchecked"),
        Column("certificate", _S, "how the optimum was proven: all bids, lp, lagrangian, search, enumeration, mip"),
        Column("task_ids", _LI, "the instance: workflow task id per task position", _DELTA),
        Column("bid_agent", _LI, "agent index per bid (a joint bid's human)"),
        Column("bid_partner", _LI, "per bid, a joint bid's robot (-1: a bid of one agent)"),
        Column("bid_ptr", _LI, "CSR offsets of each bid's tasks"),
        Column("bid_tasks", _LI, "task positions of the bids (CSR)"),
        Column("bid_values", _LF, "bid values", _BSS),
        Column(
            "bid_durations",
            _LF,
            "capacity each bid uses (s): its duration; a lone task too long for an idle agent uses its whole capacity",
            _PLAIN,
        ),
        Column("capacities", _LF, "agent capacities (s)"),
    ),
)
DECISIONS = Table(
    "decisions",
    "winning bid",
    (
        Column("cycle", _I, "the step of the round", _DELTA),
        Column("agent", _S, "the winning agent, 'human<k>+robot<j>' for a joint bid (humans pseudonymised)"),
        Column("tasks", _S, "its task ids, comma-separated", _PLAIN),
        Column("bid", _F, "the bid", _BSS),
        *(
            Column(f"term_{t}", _F, f"the bid's {t} term", _PLAIN if t in ("time", "energy", "fatigue") else _DICT)
            for t in ("value", "time", "energy", "proximity", "fatigue", "complexity")
        ),
        Column("synergy", _F, "bundle bid minus its singleton bids (0 for one task; NaN if one was not offered)"),
    ),
)
TASKS = Table(
    "tasks",
    "finished task",
    (
        Column("task", _I, "workflow task id", _DELTA),
        Column("product", _I, "its product", _DELTA),
        Column("type", _S, "task type"),
        Column("complexity", _I, "0, 1 or 2"),
        Column("agent", _S, "kind of agent that did it: human, robot or joint (a human and a robot together)"),
        Column("agent_id", _S, "the agent, 'human<k>+robot<j>' for a joint task (humans pseudonymised)"),
        Column("ready_t", _F, "when it became ready", _PLAIN),
        Column("start_t", _F, "when work started", _PLAIN),
        Column("done_t", _F, "when it was done", _PLAIN),
    ),
)
PROPOSALS = Table(
    "proposals",
    "a human's bundle the method would choose without the shield (shielded runs)",
    (
        Column("cycle", _I, "the step of the round", _DELTA),
        Column("agent", _S, "the human (pseudonymised)"),
        Column("tasks", _S, "its task ids, comma-separated", _PLAIN),
        Column("peak", _F, "the shield's peak fatigue over the bundle (look-ahead, or the certified bound)", _BSS),
        Column("admissible", _B, "peak <= threshold - margin", _PLAIN),
        Column(
            "intervened", _B, "the shielded allocation does not give the human this bundle (an intervention)", _PLAIN
        ),
    ),
)
TIMINGS = Table(
    "timings",
    "communication step",
    (
        Column("cycle", _I, "the step's index", _DELTA),
        *(
            Column(f"{part}_us", _F32, f"wall-clock microseconds spent in {part.replace('_', ' ')}")
            for part in TIMING_PARTS
        ),
    ),
)
ROUND_TIMINGS = Table(
    "round_timings",
    "auction round",
    (
        Column("cycle", _I, "the step of the round", _DELTA),
        Column("allocator_us", _F, "wall-clock microseconds of the method's own allocator", _PLAIN),
        Column("oracle_us", _F, "wall-clock microseconds of the oracle"),
    ),
)
# Compact results (``--results compact``) write this in place of ``cycles``: the fatigue and semaphore columns
# binned over a fixed span of cycles, each bin holding the maximum, so a plotted trace keeps every peak.
TRACE = Table(
    "trace",
    "bin of consecutive communication steps (compact results)",
    (
        Column("cycle", _I, "the bin's first step", _DELTA),
        Column("t", _F, "end of the bin's first step", _BSS),
        Column("fatigue", _F32, "the maximum over the bin of the most tired human's fatigue", _BSS),
        Column("semaphore", pa.int8(), "the bin's worst colour: 0 green, 1 orange, 2 red"),
        Column(f"fatigue_{REGION}", _F32, "the maximum over the bin of the region's fatigue", _BSS),
        Column(f"human{HUMAN}_fatigue", _F32, "the maximum over the bin of human k's fatigue", _BSS),
    ),
)
TABLES: dict[str, Table] = {
    t.name: t for t in (CYCLES, ROUNDS, DECISIONS, TASKS, PROPOSALS, TIMINGS, ROUND_TIMINGS, TRACE)
}


def numpy_dtype(kind: pa.DataType) -> type | np.dtype:
    """The in-memory (logged) column type of an Arrow type: ``object`` for strings (Python str), float64 for any
    float (the log keeps full precision; a float32 column is rounded where its table is built), else numpy's."""
    if pa.types.is_string(kind):
        return object
    return np.dtype(np.float64) if pa.types.is_floating(kind) else np.dtype(kind.to_pandas_dtype())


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
