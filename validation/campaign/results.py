"""The results of a campaign: one documented layout, and the one module that writes it.

Layout under an output directory ``DIR`` (README "Results layout" documents the tables)::

    DIR/manifest.json                                        what produced these results
    DIR/episodes.parquet                                     one row per finished episode (from summaries/)
    DIR/summaries/method=<m>/episode=<eeeee>.json            an episode's summary; its presence commits it
    DIR/<table>/method=<m>/episode=<eeeee>/part-0.parquet    the episode's tables: cycles, rounds, ...
    DIR/timings/method=<m>/episode=<eeeee>/part-0.parquet    wall-clock measurements (not reproducible)
    DIR/failures/method=<m>/episode=<eeeee>.json             why an episode failed; cleared by a later success
    DIR/.staging/, DIR/.lock                                 writes in progress; the writer's lock

A directory holds one results form (``campaign/compact.py``): ``full`` (every table of the episode log) or
``compact`` (no ``cycles`` or ``timings``, a binned ``trace`` and ``rounds`` without the instances); the manifest
names a form other than ``full`` under ``results``, and a run that would write another form is refused.

An episode is written atomically: every file goes first into a private directory under ``.staging/`` (same
file system), then each is moved into place with ``os.replace`` and the summary file goes last. The summary is
the commit marker: readers see only episodes that have one, a writer that dies between two moves leaves files
without a summary, and :class:`ResultsWriter` deletes those (and ``.staging/``) before it writes anything.
Ctrl-C is held back during the moves. This protects against a killed process, not against power loss (no
fsync).

Reproducibility: every episode file except those under a path containing ``timings`` is a function of the
episode's output alone, and ``episodes.parquet`` of the set of finished episodes. Parquet files are written with
fixed settings (below) and the per-column encodings the tables' fields name (``ENCODING_KEY``), chunking and
schema metadata normalised away; nothing time- or host-dependent is embedded (the footer's ``created_by`` names
the pyarrow version, which ``manifest.json`` records too).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

FORMAT_VERSION = 1
MANIFEST_FILE = "manifest.json"
EPISODES_FILE = "episodes.parquet"
SUMMARIES = "summaries"
FAILURES = "failures"
STAGING = ".staging"
LOCK_FILE = ".lock"
PART_FILE = "part-0.parquet"
# The summary key holding the episode's number of simulated cycles (the progress bar's cycles per second).
CYCLES_KEY = "cycles"
# Tables whose name contains this word hold wall-clock measurements and are exempt from reproducibility.
TIMINGS = "timings"

# Fixed writer settings: part of the reproducibility contract, so never taken from pyarrow's defaults.
PARQUET_OPTIONS: dict[str, Any] = dict(
    version="2.6",
    compression="zstd",
    # zstd level, measured on an 8-hour study episode (bench/log_size.py): 3 -> cycles 4.39 MB, all tables written
    # in ~0.2 s; 5 -> 4.15 MB, ~0.24 s; 9 -> 4.11 MB, ~0.31 s; 12 -> 3.95 MB, ~0.5 s
    compression_level=5,
    use_dictionary=True,
    write_statistics=True,
    row_group_size=1 << 20,
    data_page_size=1 << 20,
    write_batch_size=1024,
    data_page_version="1.0",
    write_page_checksum=True,  # lets a reader tell a damaged page from data
    store_schema=True,
)
# A column's Parquet encoding: a field of a table handed to write_parquet may name one in its metadata under this
# key (the episode tables take theirs from twin/tables.py, ``Column.encoding``); a field without one gets
# PARQUET_OPTIONS' dictionary encoding. The key is read, not written: the files' schemas carry no such metadata.
ENCODING_KEY = b"parquet.encoding"
_ENCODINGS = {
    "dictionary": None,
    "plain": "PLAIN",
    "byte_stream_split": "BYTE_STREAM_SPLIT",
    "delta": "DELTA_BINARY_PACKED",
}
PARTITIONING = ds.partitioning(pa.schema([("method", pa.string()), ("episode", pa.int32())]), flavor="hive")
PARTITION_COLUMNS = ("method", "episode")
_SCAN = ds.ParquetFileFormat(
    default_fragment_scan_options=ds.ParquetFragmentScanOptions(page_checksum_verification=True)
)

_TABLE_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
# '+': a shielded method, "paper+shield"; '.': a plugged allocator's label, "mypkg.alloc.greedy"
_METHOD_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
_RESERVED_TABLES = {SUMMARIES, FAILURES, "episodes", "manifest"}
MAX_EPISODES = 100_000  # five digits in the path
# Keys of manifest.json that must match when a campaign is resumed or extended in the same directory.
MANIFEST_IDENTITY = ("format", "scenario", "options", "fmu_hashes", "packages", "pseudonym_key", "allocators")
_PACKAGES = (
    "fatigue-auction",
    "fmpy",
    "pybullet",
    "highspy",
    "cvxpy",
    "numpy",
    "pandas",
    "pyarrow",
    "scipy",
    "numba",
    "tqdm",
    "dask",
    "distributed",
)


class ResultsError(ValueError):
    """A results directory or episode output that cannot be used; the message names the file or key."""


class ResultsWarning(UserWarning):
    """A damaged or missing episode file that a reader skipped; the message names the file."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a campaign. ``(method, episode)`` identifies it; ``config`` is what the episode function
    needs (scenario data, options) and must pickle (a plain dict, not a ``MappingProxyType``)."""

    method: str
    episode: int
    seed: int
    config: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False, repr=False)

    @property
    def key(self) -> tuple[str, int]:
        return (self.method, self.episode)

    def __str__(self) -> str:
        return f"{self.method}/episode={self.episode:05d}"


@dataclass(frozen=True)
class EpisodeOutput:
    """What an episode function returns: its tables and its summary metrics.

    ``tables`` maps a table name (lower case, e.g. ``cycles``, ``rounds``, ``decisions``, ``timings``) to a
    ``pyarrow.Table``; the columns ``method`` and ``episode`` are reserved (they come from the path).
    ``summary`` maps a metric name to a number or string; ``summary["cycles"]`` is the number of simulated
    cycles. Everything here except tables named ``*timings*`` must be deterministic given the spec.
    """

    tables: Mapping[str, pa.Table]
    summary: Mapping[str, float | int | str]


@dataclass(frozen=True)
class Failure:
    """Why an episode did not finish. ``kind``: ``exception``, ``invalid output`` or ``worker died``."""

    method: str
    episode: int
    seed: int
    kind: str
    error: str
    traceback: str = ""

    @classmethod
    def of(cls, spec: EpisodeSpec, kind: str, error: str, traceback: str = "") -> Failure:
        return cls(spec.method, spec.episode, spec.seed, kind, error, traceback)


@dataclass(frozen=True)
class Manifest:
    """What the caller knows about a campaign; :meth:`ResultsWriter.write_manifest` adds methods, episodes,
    seeds and package versions. ``scenario`` is the merged scenario data, ``options`` the settings that shape
    results (cycles, oracle, cadence...), ``fmu_hashes`` maps an FMU to its SHA-256, ``command`` defaults to
    ``sys.argv``, ``fmu_findings`` maps an FMU to its advisory findings (code, severity, clause, message),
    ``pseudonym_key`` is the fingerprint of the key that pseudonymised the humans ("" when
    none did; never the key itself), ``results`` the results form (``campaign/compact.py``: ``full`` or
    ``compact``; the manifest names it only when it is not ``full``, so full results keep their manifest);
    ``parameter_draws`` (a per-person parameter spread, ``twin/spread.py``) gives, for an episode's seed, what
    the spread drew for it (the manifest records it per seed of its episodes; None: no spread, no record)."""

    scenario: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    fmu_hashes: Mapping[str, str] = field(default_factory=dict)
    fmu_findings: Mapping[str, Sequence[Mapping[str, str]]] = field(default_factory=dict)
    command: Sequence[str] | None = None
    pseudonym_key: str = ""
    # Per plugged allocator (by its method name): its import path, package, version and source hash.
    allocators: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    results: str = "full"
    parameter_draws: Callable[[int], Mapping[str, Any]] | None = None


def results_form(manifest: Mapping[str, Any]) -> str:
    """The results form a manifest (``manifest.json`` as read) records: ``full`` unless it names another."""
    return str(manifest.get("results", "full"))


# ----------------------------------------------------------------------------------------------- checks


def check_spec(spec: EpisodeSpec) -> None:
    """Raise :class:`ResultsError` unless ``spec`` can name files."""
    # Checked as any values: a caller's spec may hold what its annotations do not allow.
    method: object = spec.method
    episode: object = spec.episode
    seed: object = spec.seed
    if not isinstance(method, str) or not _METHOD_NAME.match(method):
        raise ResultsError(f"method {method!r}: use letters, digits, '_', '+' and '-' only")
    if isinstance(episode, bool) or not isinstance(episode, int) or not 0 <= episode < MAX_EPISODES:
        raise ResultsError(f"{method}: episode {episode!r} must be an integer in [0, {MAX_EPISODES})")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ResultsError(f"{spec}: seed {seed!r} must be an integer in [0, 2**63)")


def check_output(spec: EpisodeSpec, output: Any) -> EpisodeOutput:
    """``output`` with summary values as plain Python scalars; :class:`ResultsError` naming the bad part."""
    if not isinstance(output, EpisodeOutput):
        raise ResultsError(f"{spec}: the episode function returned {type(output).__name__}, not EpisodeOutput")
    # Checked as any values: an episode function's output may hold what its annotations do not allow.
    tables: Iterable[tuple[object, object]] = output.tables.items()
    for name, table in tables:
        if not isinstance(name, str) or not _TABLE_NAME.match(name) or name in _RESERVED_TABLES:
            raise ResultsError(
                f"{spec}: table name {name!r}: use lower-case letters, digits and '_', "
                f"not one of {sorted(_RESERVED_TABLES)}"
            )
        if not isinstance(table, pa.Table):
            raise ResultsError(f"{spec}: table {name!r} is a {type(table).__name__}, not a pyarrow.Table")
        clash = sorted(set(table.column_names) & set(PARTITION_COLUMNS))
        if clash:
            raise ResultsError(f"{spec}: table {name!r} has reserved column {clash[0]!r} (it comes from the path)")
    summary: dict[str, float | int | str] = {}
    given: Iterable[tuple[object, object]] = output.summary.items()
    for key, value in given:
        if not isinstance(key, str) or key in ("method", "episode", "seed"):
            raise ResultsError(f"{spec}: summary key {key!r} is reserved or not a string")
        summary[key] = _scalar(value, f"{spec}: summary[{key!r}]")
    return EpisodeOutput(dict(output.tables), summary)


def _scalar(value: Any, where: str) -> float | int | str | bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    raise ResultsError(f"{where}: {value!r} is not a number or string")


# ----------------------------------------------------------------------------------------------- paths


def episode_dir(spec_or_key: EpisodeSpec | tuple[str, int]) -> Path:
    """``method=<m>/episode=<eeeee>``: the hive partition of an episode, relative to a table folder."""
    method, episode = spec_or_key.key if isinstance(spec_or_key, EpisodeSpec) else spec_or_key
    return Path(f"method={method}") / f"episode={episode:05d}"


def table_path(out_dir: str | Path, name: str, key: EpisodeSpec | tuple[str, int]) -> Path:
    return Path(out_dir) / name / episode_dir(key) / PART_FILE


def summary_path(out_dir: str | Path, key: EpisodeSpec | tuple[str, int]) -> Path:
    return Path(out_dir) / SUMMARIES / episode_dir(key).with_suffix(".json")


def failure_path(out_dir: str | Path, key: EpisodeSpec | tuple[str, int]) -> Path:
    return Path(out_dir) / FAILURES / episode_dir(key).with_suffix(".json")


def is_wall_clock(path: str | Path) -> bool:
    """Whether a results file holds wall-clock measurements (so it is not expected to reproduce)."""
    return TIMINGS in str(path)


def _partition_keys(folder: Path, suffix: str = "") -> Iterator[tuple[tuple[str, int], Path]]:
    """``((method, episode), path)`` for every ``method=*/episode=*<suffix>`` entry under ``folder``."""
    if not folder.is_dir():
        return
    for mdir in sorted(folder.glob("method=*")):
        method = mdir.name.removeprefix("method=")
        for edir in sorted(mdir.glob(f"episode=*{suffix}")):
            number = edir.name.removeprefix("episode=").removesuffix(suffix)
            if number.isdigit():
                yield (method, int(number)), edir


# ----------------------------------------------------------------------------------------------- files


def _normalise(table: pa.Table) -> pa.Table:
    # Chunk boundaries can move page boundaries, and pandas-made tables carry version metadata: drop both.
    return table.replace_schema_metadata(None).combine_chunks()


def write_parquet(table: pa.Table, path: str | Path) -> None:
    """Write ``table`` with the fixed settings of this layout and the encodings its fields name (see
    ``ENCODING_KEY``); same table -> same bytes."""
    options = dict(PARQUET_OPTIONS)
    if any(f.metadata and ENCODING_KEY in f.metadata for f in table.schema):
        options.update(column_options(table.schema))
        table = pa.Table.from_arrays(table.columns, schema=pa.schema([f.remove_metadata() for f in table.schema]))
    pq.write_table(_normalise(table), path, **options)


def column_options(schema: pa.Schema) -> dict[str, Any]:
    """The writer's per-column options (``use_dictionary``, ``column_encoding``) for the encodings that the
    fields of ``schema`` name; ResultsError for an unknown encoding or one on a column of a type it cannot take."""
    dictionary: list[str] = []
    encodings: dict[str, str] = {}
    for f in schema:
        name = (f.metadata or {}).get(ENCODING_KEY, b"dictionary").decode()
        if name not in _ENCODINGS:
            raise ResultsError(f"column {f.name!r}: unknown Parquet encoding {name!r} (one of {', '.join(_ENCODINGS)})")
        leaves = _leaf_paths(f.name, f.type)
        encoding = _ENCODINGS[name]
        if encoding is None:
            dictionary.extend(leaves)
            continue
        kind = f.type.value_type if pa.types.is_list(f.type) or pa.types.is_large_list(f.type) else f.type
        fits = {
            "plain": True,
            "byte_stream_split": pa.types.is_floating(kind) or pa.types.is_integer(kind),
            "delta": pa.types.is_integer(kind),
        }[name]
        if len(leaves) != 1 or not fits:
            raise ResultsError(f"column {f.name!r}: encoding {name!r} does not fit its type {f.type}")
        encodings[leaves[0]] = encoding
    return {"use_dictionary": dictionary, "column_encoding": encodings or None}


def _leaf_paths(name: str, kind: pa.DataType) -> list[str]:
    """The Parquet column paths under an Arrow field (compliant nested types: ``<list>.list.element``)."""
    if pa.types.is_list(kind) or pa.types.is_large_list(kind) or pa.types.is_fixed_size_list(kind):
        return _leaf_paths(f"{name}.list.element", kind.value_type)
    if pa.types.is_struct(kind):
        return [
            p for i in range(kind.num_fields) for p in _leaf_paths(f"{name}.{kind.field(i).name}", kind.field(i).type)
        ]
    if pa.types.is_map(kind):
        return [
            *_leaf_paths(f"{name}.key_value.key", kind.key_type),
            *_leaf_paths(f"{name}.key_value.value", kind.item_type),
        ]
    return [name]


def _dump_json(record: Any) -> str:
    return json.dumps(record, indent=1, allow_nan=True, default=str) + "\n"


def _write_json_atomic(path: Path, record: Any, staging: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".json", dir=staging)
    with os.fdopen(fd, "w") as fh:
        fh.write(_dump_json(record))
    os.replace(tmp, path)


# The signals that stop a campaign cleanly (Ctrl-C; SIGTERM through the engine's handler), held back in a commit.
_DEFERRED = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back until the block ends, so a commit is never cut in half (main thread only); a
    signal that came is then handled as it would have been. An ignored signal stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[Any] = []
    previous = {
        s: signal.signal(s, lambda *args: caught.append(args))
        for s in _DEFERRED
        if signal.getsignal(s) != signal.SIG_IGN
    }
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if caught:
            signum, frame = caught[0]
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)  # the usual handler: raises KeyboardInterrupt here
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


# ----------------------------------------------------------------------------------------------- writer


class ResultsWriter:
    """The only writer of a results directory. Use as a context manager: it takes the directory's lock (one
    campaign per directory at a time) and clears what an interrupted writer left behind."""

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.staging = self.dir / STAGING
        self._lock_fh: Any = None

    def __enter__(self) -> ResultsWriter:
        self.dir.mkdir(parents=True, exist_ok=True)
        self._lock_fh = open(self.dir / LOCK_FILE, "a")
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            pass
        else:
            try:
                fcntl.flock(self._lock_fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self._lock_fh.close()
                raise ResultsError(f"{self.dir}: another campaign is writing here (lock {LOCK_FILE})") from None
        self.clean_partial()
        return self

    def __exit__(self, *exc: Any) -> None:
        shutil.rmtree(self.staging, ignore_errors=True)
        if self._lock_fh is not None:
            self._lock_fh.close()  # releases the flock
            self._lock_fh = None

    # -- state on disk

    def committed(self) -> dict[tuple[str, int], dict[str, Any]]:
        """Summary record of every finished episode, by ``(method, episode)``."""
        return _committed(self.dir)

    def clean_partial(self) -> None:
        """Delete staging leftovers, episode files without a summary, and failures of finished episodes."""
        shutil.rmtree(self.staging, ignore_errors=True)
        self.staging.mkdir(parents=True)
        done = self.committed()
        for folder in self.dir.iterdir():
            if not folder.is_dir() or folder.name.startswith(".") or folder.name == SUMMARIES:
                continue
            if folder.name == FAILURES:
                for key, path in _partition_keys(folder, ".json"):
                    if key in done:
                        path.unlink()
                continue
            for key, path in _partition_keys(folder):
                if key not in done or folder.name not in done[key]["tables"]:
                    shutil.rmtree(path)

    # -- writing

    def write_episode(self, spec: EpisodeSpec, output: EpisodeOutput) -> None:
        """Write one finished episode atomically (see the module docstring); an episode is written once."""
        check_spec(spec)
        output = check_output(spec, output)
        marker = summary_path(self.dir, spec)
        if marker.exists():
            raise ResultsError(f"{marker}: episode {spec} is already written; delete its files to redo it")
        stage = Path(tempfile.mkdtemp(prefix=f"{spec.method}.{spec.episode:05d}.", dir=self.staging))
        try:
            moves = []
            for name in sorted(output.tables):
                src = stage / f"{name}.parquet"
                write_parquet(output.tables[name], src)
                moves.append((src, table_path(self.dir, name, spec)))
            record = {
                "method": spec.method,
                "episode": spec.episode,
                "seed": spec.seed,
                "tables": sorted(output.tables),
                "summary": dict(output.summary),
            }
            (stage / "summary.json").write_text(_dump_json(record))
            moves.append((stage / "summary.json", marker))  # last: the commit
            with _signals_deferred():
                for src, dst in moves:
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
                failure_path(self.dir, spec).unlink(missing_ok=True)
        finally:
            shutil.rmtree(stage, ignore_errors=True)

    def write_failure(self, failure: Failure) -> None:
        key = (failure.method, failure.episode)
        _write_json_atomic(failure_path(self.dir, key), dataclasses.asdict(failure), self.staging)

    def write_episodes(self) -> pd.DataFrame:
        """Rebuild ``episodes.parquet`` from the summaries; returns it as a DataFrame."""
        table = episodes_table(self.dir)
        fd, tmp = tempfile.mkstemp(suffix=".parquet", dir=self.staging)
        os.close(fd)
        write_parquet(table, tmp)
        os.replace(tmp, self.dir / EPISODES_FILE)
        return table.to_pandas()

    def write_manifest(self, manifest: Manifest, specs: Iterable[EpisodeSpec]) -> dict[str, Any]:
        """Write ``manifest.json`` for ``specs``; in a directory that already has one, the scenario, options,
        FMU hashes and package versions must match and the episodes are merged (a campaign can be resumed or
        extended, never mixed with a different one)."""
        record: dict[str, Any] = json.loads(
            _dump_json(
                {
                    "format": FORMAT_VERSION,
                    "scenario": manifest.scenario,
                    "options": manifest.options,
                    "fmu_hashes": manifest.fmu_hashes,
                    "fmu_findings": manifest.fmu_findings,
                    "packages": package_versions(),
                    "command": list(sys.argv if manifest.command is None else manifest.command),
                    "pseudonym_key": manifest.pseudonym_key,
                }
            )
        )
        if manifest.allocators:
            record["allocators"] = json.loads(_dump_json(manifest.allocators))
        if manifest.results != "full":
            record["results"] = manifest.results
        episodes = {(s.method, s.episode): s.seed for s in specs}
        path = self.dir / MANIFEST_FILE
        if path.exists():
            old = read_manifest(self.dir)
            here, now = results_form(old), results_form(record)
            if here != now:
                raise ResultsError(
                    f"{path}: the results here are in the {here!r} form and this run writes the {now!r} form; "
                    f"one directory holds one form: resume with --results {here}, or write to a new output directory"
                )
            for key in MANIFEST_IDENTITY:
                where = _first_difference(old.get(key), record.get(key), key)
                if where is not None:
                    raise ResultsError(
                        f"{path}: this run differs from the results already here at {where}; "
                        f"write to a new output directory"
                    )
            for item in old.get("episodes", []):
                episode = (item["method"], item["episode"])
                if episodes.setdefault(episode, item["seed"]) != item["seed"]:
                    raise ResultsError(
                        f"{path}: episode {episode[0]}/{episode[1]} has seed {item['seed']} here, "
                        f"{episodes[episode]} in this run; write to a new output directory"
                    )
        record["methods"] = sorted({m for m, _ in episodes})
        record["episodes"] = [{"method": m, "episode": e, "seed": episodes[m, e]} for m, e in sorted(episodes)]
        if manifest.parameter_draws is not None:  # a pure function of the seed: every episode's, merged or new
            draws = manifest.parameter_draws
            record["parameter_draws"] = json.loads(
                _dump_json({str(seed): draws(seed) for seed in sorted(set(episodes.values()))})
            )
        _write_json_atomic(path, record, self.staging)
        return record


def _first_difference(a: Any, b: Any, where: str) -> str | None:
    """The dotted key where two JSON values first differ, with both values; None when equal."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            found = _first_difference(a.get(key), b.get(key), f"{where}.{key}")
            if found is not None:
                return found
        return None
    if a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
        return None
    return f"'{where}' ({a!r} there, {b!r} now)"


# ----------------------------------------------------------------------------------------------- readers


def _committed(out_dir: Path, methods: Sequence[str] | None = None) -> dict[tuple[str, int], dict[str, Any]]:
    done = {}
    for key, path in _partition_keys(out_dir / SUMMARIES, ".json"):
        if methods is not None and key[0] not in methods:
            continue
        try:
            done[key] = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            warnings.warn(
                f"{path}: unreadable summary, episode treated as not finished ({exc})", ResultsWarning, stacklevel=3
            )
    return done


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    path = Path(out_dir) / MANIFEST_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: no manifest; is {out_dir} a results directory?") from None
    except ValueError as exc:
        raise ResultsError(f"{path}: not valid JSON ({exc})") from None


def list_tables(out_dir: str | Path) -> list[str]:
    """Names of the tables the finished episodes wrote."""
    return sorted({name for rec in _committed(Path(out_dir)).values() for name in rec["tables"]})


def episodes_table(out_dir: str | Path, methods: Sequence[str] | None = None) -> pa.Table:
    """One row per finished episode: ``method``, ``episode``, ``seed``, then the summary metrics in the order
    they first appear (null where an episode lacks one)."""
    records = [rec for _, rec in sorted(_committed(Path(out_dir), methods).items())]
    keys: dict[str, None] = {}
    for rec in records:
        keys.update(dict.fromkeys(rec["summary"]))
    columns: dict[str, pa.Array] = {
        "method": pa.array([r["method"] for r in records], pa.string()),
        "episode": pa.array([r["episode"] for r in records], pa.int32()),
        "seed": pa.array([r["seed"] for r in records], pa.int64()),
    }
    for key in keys:
        try:
            columns[key] = pa.array([r["summary"].get(key) for r in records])
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise ResultsError(f"{out_dir}: summary metric {key!r} mixes kinds across episodes ({exc})") from None
    return pa.table(columns)


def read_episodes(out_dir: str | Path, methods: Sequence[str] | None = None) -> pd.DataFrame:
    """The episode summary table, built from the summaries (so it matches the episode files)."""
    return episodes_table(out_dir, methods).to_pandas()


def read_failures(out_dir: str | Path) -> list[Failure]:
    """The recorded failures of episodes that have not finished since."""
    out = Path(out_dir)
    done = _committed(out)
    failures = []
    for key, path in _partition_keys(out / FAILURES, ".json"):
        if key not in done:
            failures.append(Failure(**json.loads(path.read_text())))
    return failures


def read_table(
    out_dir: str | Path, name: str, methods: Sequence[str] | None = None, columns: Sequence[str] | None = None
) -> pd.DataFrame:
    """Table ``name`` of every finished episode, with ``method`` and ``episode`` columns first, sorted by them.

    A missing or damaged episode file is skipped with a :class:`ResultsWarning` naming it; the skipped paths
    are also in ``df.attrs["skipped"]``. Episodes whose schemas differ are unified (missing columns -> null).
    """
    out = Path(out_dir)
    paths: list[Path] = []
    skipped: list[tuple[Path, str]] = []
    schemas: list[pa.Schema] = []
    committed = _committed(out, methods)
    known = {table for rec in committed.values() for table in rec["tables"]}
    if committed and name not in known and name not in list_tables(out):
        raise ResultsError(f"{out}: no table {name!r} (tables: {', '.join(sorted(known))})")
    for key, rec in sorted(committed.items()):
        if name not in rec["tables"]:
            continue
        path = table_path(out, name, key)
        try:
            schemas.append(pq.read_schema(path))  # a truncated or overwritten file fails here
            paths.append(path)
        except FileNotFoundError:
            skipped.append((path, "file missing"))
        except (OSError, pa.ArrowException) as exc:
            skipped.append((path, str(exc)))
    if paths:
        schema = pa.unify_schemas(schemas, promote_options="permissive")
        schema = pa.schema([*PARTITIONING.schema, *(f for f in schema if f.name not in PARTITION_COLUMNS)])
        if columns is not None:
            unknown = [c for c in columns if c not in schema.names]
            if unknown:
                raise ResultsError(f"{out / name}: no column {unknown[0]!r} (columns: {', '.join(schema.names)})")
            schema = pa.schema([schema.field(c) for c in dict.fromkeys([*PARTITION_COLUMNS, *columns])])
        table = _scan(out / name, paths, schema, skipped)
    else:
        table = pa.table({"method": pa.array([], pa.string()), "episode": pa.array([], pa.int32())})
    for path, reason in skipped:
        warnings.warn(f"{path}: skipped ({reason})", ResultsWarning, stacklevel=2)
    frame = table.to_pandas()
    frame.attrs["skipped"] = [str(p) for p, _ in skipped]
    return frame


def _scan(base: Path, paths: list[Path], schema: pa.Schema, skipped: list[tuple[Path, str]]) -> pa.Table:
    def dataset(files: list[Path]) -> ds.Dataset:
        return ds.dataset(
            [str(p) for p in files],
            schema=schema,
            format=_SCAN,
            partitioning=PARTITIONING,
            partition_base_dir=str(base),
        )

    try:
        table = dataset(paths).to_table()
    except (OSError, pa.ArrowException):
        # A damaged page somewhere: read file by file to name it and keep the rest.
        parts = []
        for path in paths:
            try:
                parts.append(dataset([path]).to_table())
            except (OSError, pa.ArrowException) as exc:
                skipped.append((path, str(exc)))
        table = pa.concat_tables(parts) if parts else schema.empty_table()
    return table.take(pc.sort_indices(table, [("method", "ascending"), ("episode", "ascending")]))
