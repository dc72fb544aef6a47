"""Benchmark: the bytes one shift episode takes in each results form (full, compact), and the shift study's size.

Runs one episode (default: 1 simulated hour of the ``shift`` scenario, method paper, the oracle on every round,
event-triggered auctions, campaign seed 1, ``workflow.demand`` 1.0), turns its log into the tables of each form
as a campaign worker does (one run, so both forms hold the same episode), writes each table with the results
writer's settings and prints the sizes. The per-shift figures scale the episode to 8 hours (the tables grow with
time: rows per cycle, per round, per task); ``study_mb`` multiplies by the shifts of ``experiments/shift.toml``
(:data:`STUDY_SHIFTS`). Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import secrets
import tempfile
import time
from pathlib import Path

import pyarrow as pa

from fatigue_auction.twin.episode_config import EpisodeConfig, EpisodeOptions
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign.compact import FORMS
from fatigue_auction.validation.campaign.engine import plan_campaign
from fatigue_auction.validation.campaign.episode import episode_config, episode_output
from fatigue_auction.validation.campaign.results import _dump_json, write_parquet

SHIFT_HOURS = 8.0
STUDY_SHIFTS = 1440  # experiments/shift.toml: 2 demand levels x 12 methods x 30 shifts
MB = 1e6


def table_bytes(table: pa.Table, path: str) -> int:
    write_parquet(table, path)
    with open(path, "rb") as fh:
        return len(fh.read())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="shift")
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--method", default="paper")
    parser.add_argument("--oracle", choices=("highs", "off"), default="highs")
    parser.add_argument("--demand", type=float, default=1.0, help="workflow.demand")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--keep", type=Path, default=None, help="write the tables here instead of a temporary dir")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario).with_overrides({"workflow.demand": args.demand})
    cycles = max(1, round(args.hours * 3600 * scenario.section("episode", EpisodeConfig).frequency_hz))
    options = {"cycles": cycles, "oracle": args.oracle, "cadence": "event"}
    key = secrets.token_bytes(32)
    (spec,) = plan_campaign([args.method], 1, args.seed, episode_config(scenario, options, key))
    episode = Episode(scenario, EpisodeOptions(method=spec.method, seed=spec.seed, **options))
    t0 = time.perf_counter()
    log = episode.run()
    run_s = time.perf_counter() - t0
    hours = cycles / scenario.section("episode", EpisodeConfig).frequency_hz / 3600
    scale = SHIFT_HOURS / hours
    result: dict[str, object] = {
        "scenario": args.scenario,
        "method": args.method,
        "oracle": args.oracle,
        "demand": args.demand,
        "hours": round(hours, 4),
        "run_s": round(run_s, 1),
    }
    summaries = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for form in FORMS:
            output = episode_output(log, episode.h, scenario, key, form)
            summaries[form] = output.summary
            sizes = {
                name: table_bytes(table, str(folder / f"{form}-{name}.parquet")) / MB
                for name, table in sorted(output.tables.items())
            }
            sizes["summary"] = len(_dump_json(dict(output.summary)).encode()) / MB
            total = sum(sizes.values())
            for name, size in sizes.items():
                print(f"{form:8s} {name:14s} {size:8.3f} MB")
            result[form] = {
                "tables_mb": {k: round(v, 4) for k, v in sizes.items()},
                "episode_mb": round(total, 3),
                "mb_per_shift": round(total * scale, 3),
                "study_mb": round(total * scale * STUDY_SHIFTS, 1),
            }
    if summaries["full"] != summaries["compact"]:
        raise SystemExit("the two forms' summaries differ")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
