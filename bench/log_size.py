"""Benchmark: the bytes of one shift-length episode's tables, as the campaign writes them.

Runs one episode (default: 8 simulated hours of the study's scenario, method paper, oracle off, event-triggered
auctions, campaign seed 1 as ``fatigue-auction run`` plans it), builds its tables as a campaign worker does and
writes each with the results writer's settings, then prints every table's size and write time and every
column's compressed size, physical type and encodings (from the Parquet footer). Target: the cycles table at
full resolution (one row per communication step) in at most 5 MB per 8-hour episode. ``--scenario cell_2x2``
measures the bundled two-robot, two-human cell. Last line: one JSON object (``cycles_mb_per_shift``: the
cycles table scaled to 8 hours; ``tables_mb``: every table's MB as written; ``float32_fatigue_column_mb``: the
largest float32 fatigue column, i.e. what one more such column costs per episode of this length).
"""

from __future__ import annotations

import argparse
import json
import secrets
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

from fatigue_auction.twin.episode_config import EpisodeConfig
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign.engine import plan_campaign
from fatigue_auction.validation.campaign.episode import episode_config, run_episode
from fatigue_auction.validation.campaign.results import write_parquet

TARGET_CYCLES_MB = 5.0
SHIFT_HOURS = 8.0
MB = 1e6


def column_sizes(path: Path) -> list[tuple[str, int, str, tuple[str, ...]]]:
    """(column path, compressed bytes over all row groups, physical type, encodings) per Parquet column."""
    meta = pq.ParquetFile(path).metadata
    out = []
    for c in range(meta.num_columns):
        first = meta.row_group(0).column(c)
        size = sum(meta.row_group(r).column(c).total_compressed_size for r in range(meta.num_row_groups))
        out.append((first.path_in_schema, size, first.physical_type, tuple(first.encodings)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario TOML or bundled name (default: the study's)")
    parser.add_argument("--hours", type=float, default=SHIFT_HOURS)
    parser.add_argument("--method", default="paper")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (episode 0's seed derives from it)")
    parser.add_argument("--cadence", choices=("cycle", "event"), default="event")
    parser.add_argument("--keep", type=Path, default=None, help="write the tables here instead of a temporary dir")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    cycles = max(1, round(args.hours * 3600 * scenario.section("episode", EpisodeConfig).frequency_hz))
    options = {"cycles": cycles, "oracle": "off", "cadence": args.cadence}
    (spec,) = plan_campaign([args.method], 1, args.seed, episode_config(scenario, options, secrets.token_bytes(32)))
    t0 = time.perf_counter()
    output = run_episode(spec)
    run_s = time.perf_counter() - t0

    sizes: dict[str, float] = {}
    write_s: dict[str, float] = {}
    fatigue_columns: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        for name, table in sorted(output.tables.items()):
            path = out / f"{name}.parquet"
            t0 = time.perf_counter()
            write_parquet(table, path)
            write_s[name] = time.perf_counter() - t0
            sizes[name] = path.stat().st_size / MB
            print(
                f"{name:14s} {sizes[name]:8.3f} MB  {table.num_rows:7d} rows  written in {write_s[name] * 1e3:6.1f} ms"
            )
            for column, size, physical, encodings in column_sizes(path):
                print(f"    {column:28s} {size / MB:8.3f} MB  {physical:10s} {','.join(encodings)}")
                if name == "cycles" and column.startswith("fatigue") and physical == "FLOAT":
                    fatigue_columns.append(size)
    hours = cycles / scenario.section("episode", EpisodeConfig).frequency_hz / 3600
    cycles_mb = sizes.get("cycles", 0.0)
    print(
        json.dumps(
            {
                "scenario": args.scenario or "study",
                "hours": round(hours, 4),
                "cycles": cycles,
                "run_s": round(run_s, 1),
                "cycles_mb": round(cycles_mb, 3),
                "cycles_mb_per_shift": round(cycles_mb * SHIFT_HOURS / hours, 3),
                "target_cycles_mb_per_shift": TARGET_CYCLES_MB,
                "tables_mb": {k: round(v, 3) for k, v in sizes.items()},
                "total_mb": round(sum(sizes.values()), 3),
                "write_ms": {k: round(v * 1e3, 1) for k, v in write_s.items()},
                "float32_fatigue_column_mb": round(max(fatigue_columns) / MB, 3) if fatigue_columns else None,
            }
        )
    )


if __name__ == "__main__":
    main()
