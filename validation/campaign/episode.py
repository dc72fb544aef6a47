"""The campaign's episode function: one co-simulation episode from an EpisodeSpec to its tables and summary.

Module-level and picklable, so the process pool and Dask workers can call it. ``spec.config`` carries the
merged scenario data (``scenario``, ``source``), the run options (``options``: the fields of
:class:`fatigue_auction.twin.episode_config.EpisodeOptions` other than method and seed) and, when the campaign
has plugged allocators, ``allocators``: per label its ``target`` (``module:function``) and ``import_root``.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pyarrow as pa

from fatigue_auction.allocators.agents import AgentKind, kind_of
from fatigue_auction.allocators.plugged import add_import_root
from fatigue_auction.twin.episode_config import EpisodeConfig, EpisodeOptions
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.scenario import Scenario
from fatigue_auction.twin.semaphore import SemaphoreConfig
from fatigue_auction.twin.shield import ShieldConfig
from fatigue_auction.twin.tables import TABLES
from fatigue_auction.twin.workflow import WorkflowConfig
from fatigue_auction.validation.analysis.metrics import episode_metrics
from fatigue_auction.validation.campaign.compact import (
    COMPACT,
    FULL,
    LEFT_OUT,
    check_form,
    compact_rounds,
    trace_columns,
)
from fatigue_auction.validation.campaign.results import ENCODING_KEY, EpisodeOutput, EpisodeSpec


@dataclass(frozen=True)
class PrivacyConfig:
    pseudonymise: bool
    fatigue_detail: Literal["full", "semaphore"]


def pseudonym(agent_id: str, key: bytes) -> str:
    """A keyed hash of a human id (12 hex digits), stable for a given key (see ``campaign/keys.py``)."""
    return "op-" + hmac.new(key, agent_id.encode(), hashlib.sha256).hexdigest()[:12]


def episode_config(
    scenario: Scenario, options: Mapping[str, Any], pseudonym_key: bytes | None = None, results: str = FULL
) -> dict[str, Any]:
    """The ``config`` of an EpisodeSpec: plain, picklable data. ``pseudonym_key`` (the campaign's, from
    :func:`~fatigue_auction.validation.campaign.keys.campaign_key`) is needed when the scenario pseudonymises;
    ``results`` is the results form (:mod:`.compact`)."""
    config = {"scenario": _plain(scenario.data), "source": scenario.source, "options": dict(options)}
    if pseudonym_key is not None:
        config["pseudonym_key"] = pseudonym_key.hex()
    if check_form(results) != FULL:
        config["results"] = results
    return config


def run_episode(spec: EpisodeSpec, progress: Callable[[float], None] | None = None) -> EpisodeOutput:
    """One episode; ``progress`` (the campaign's simulated-time bar) gets the simulated seconds done."""
    scenario = Scenario(spec.config["scenario"], spec.config.get("source", "scenario"))
    plugged = spec.config.get("allocators", {})
    for entry in plugged.values():  # a module of the driver's working directory imports here too
        add_import_root(entry["import_root"])
    options = EpisodeOptions(
        method=spec.method,
        seed=spec.seed,
        allocators={label: e["target"] for label, e in plugged.items()} or None,
        **spec.config.get("options", {}),
    )
    episode = Episode(scenario, options)
    log = episode.run(progress=progress)
    key = spec.config.get("pseudonym_key")
    form = spec.config.get("results", FULL)
    return episode_output(log, episode.h, scenario, bytes.fromhex(key) if key is not None else None, form)


def episode_output(
    log, h: float, scenario: Scenario, pseudonym_key: bytes | None = None, form: str = FULL
) -> EpisodeOutput:
    """Turn an episode's in-memory log into the results tables and its summary row. A scenario that
    pseudonymises needs ``pseudonym_key``: there is no default key, since anyone with the code could use it.
    ``form`` is the results form (:mod:`.compact`); the summary is the same in every form."""
    check_form(form)
    cycles = log.columns  # (a new dict of new arrays on every access)
    for name, values in sorted(log.fatigue_columns.items()):  # per region, then per human
        cycles[name] = values
    cycles = as_stored("cycles", cycles)  # the summary comes from the values the file holds (float32 fatigue)
    grid = float(scenario.data["sustainability"]["grid_kg_co2_per_kwh"])
    agents = scenario.data["agents"]
    warmup = scenario.section("episode", EpisodeConfig).warmup_s
    if warmup == "auto":
        warmup = WorkflowConfig.from_scenario(scenario).flow_time_s()
    timings = as_stored("timings", {"cycle": cycles["cycle"], **{f"{k}_us": v for k, v in log.timings.items()}})
    privacy = scenario.section("privacy", PrivacyConfig)
    written = cycles
    if privacy.fatigue_detail == "semaphore":
        written = {
            k: v
            for k, v in cycles.items()
            if not (k == "fatigue" or k.startswith("fatigue_") or k.endswith("_fatigue"))
        }
    decisions, tasks, proposals = dict(log.decision_rows), dict(log.task_rows), dict(log.proposal_rows)
    if privacy.pseudonymise:
        if not pseudonym_key:
            raise ValueError(
                "the scenario pseudonymises the humans (privacy.pseudonymise) but no pseudonym key "
                "was given: pass one to episode_config (start_campaign does)"
            )

        def hidden(a: str) -> str:  # a joint agent ("human0+robot1") hides its human
            return "+".join(pseudonym(p, pseudonym_key) if kind_of(p) is AgentKind.HUMAN else p for p in a.split("+"))

        names = {a: hidden(a) for a in {*decisions["agent"], *tasks["agent_id"], *proposals["agent"]}}
        decisions["agent"] = [names[a] for a in decisions["agent"]]
        proposals["agent"] = [names[a] for a in proposals["agent"]]
        tasks["agent_id"] = [names[a] for a in tasks["agent_id"]]
    # From the stored values and the agent ids as written, so that the files give the same summary (all of it
    # unless the fatigue columns were left out).
    shield = scenario.section("shield", ShieldConfig)
    limit = shield.limit(scenario.section("semaphore", SemaphoreConfig).red_min)
    summary = episode_metrics(
        cycles, tasks, log.rounds, h, grid, agents["robots"], agents["humans"], warmup, proposals, limit
    )
    parts = [
        ("cycles", written),
        ("rounds", log.rounds),
        ("decisions", decisions),
        ("tasks", tasks),
        ("proposals", proposals),
        ("timings", timings),
        ("round_timings", log.round_timings),
    ]
    if form == COMPACT:  # after the summary: it comes from every cycle, whatever the form leaves out
        kept = {"rounds": compact_rounds(log.rounds), "trace": trace_columns(written, h)}
        parts = [(n, kept.get(n, c)) for n, c in parts if n not in LEFT_OUT] + [("trace", kept["trace"])]
    tables = {name: _table(name, columns) for name, columns in parts}
    return EpisodeOutput(tables, summary)


def as_stored(name: str, columns: Mapping[str, Any]) -> dict[str, Any]:
    """``columns`` with every float array rounded to its stored type (the log keeps float64; a float32 column
    of the schema, e.g. fatigue, is rounded to nearest float32 and held as float64 again), so that metrics
    computed from them are what the same metrics give on the written file."""
    out = dict(columns)
    for column, values in columns.items():
        kind = TABLES[name].column(column).type
        if pa.types.is_floating(kind) and kind != pa.float64() and isinstance(values, np.ndarray):
            out[column] = values.astype(kind.to_pandas_dtype()).astype(np.float64)
    return out


def _table(name: str, columns: Mapping[str, Any]) -> pa.Table:
    """The log's columns as an Arrow table typed by the schema (so an episode whose table is empty, e.g. a
    baseline's rounds, writes the same schema as any other), each field naming its Parquet encoding for the
    results writer; a column the schema lacks raises KeyError. A float32 column is rounded to nearest."""
    schema = TABLES[name]
    fields, arrays = [], []
    for column, values in columns.items():
        spec = schema.column(column)
        kind = spec.type
        data = values
        if isinstance(values, np.ndarray) and values.dtype == object:
            data = values.tolist()
        elif isinstance(values, np.ndarray) and pa.types.is_floating(kind):
            data = values.astype(kind.to_pandas_dtype(), copy=False)  # (pa.array would not say how it rounds)
        if pa.types.is_list(kind) and data and isinstance(data[0], np.ndarray):
            arrays.append(_list_array(data, kind))
        else:
            arrays.append(pa.array(data, type=kind))
        fields.append(pa.field(column, kind, metadata={ENCODING_KEY: spec.encoding.encode()}))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def _list_array(rows: list[np.ndarray], kind: pa.ListType) -> pa.ListArray:
    """A list column from one array per row, built from the rows joined and their offsets (what
    ``pa.array`` of the rows as lists gives, without a Python object per element)."""
    offsets = np.zeros(len(rows) + 1, dtype=np.int32)
    np.cumsum([len(row) for row in rows], out=offsets[1:])
    flat = pa.array(np.concatenate(rows), type=kind.value_type)  # (a safe cast: an overflow raises)
    return pa.ListArray.from_arrays(pa.array(offsets), flat, type=kind)


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
