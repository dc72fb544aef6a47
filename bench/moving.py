"""Benchmark: the cell's moving steps (cycles in which an arm or a human moves), in microseconds per cycle.

Times every ``Cell.advance`` call of whole episodes that is not answered by the still-step shortcut (process
CPU microseconds: the machine may be shared) on a 1-hour ``shift`` episode (``paper``, oracle off) and on the
study cell (``paper``, 2500 cycles), and splits a moving cycle into its parts (the sweeps, the pose batches,
the capsule bounds, PyBullet's poses and closest-point queries, the speed scales). It also counts how many
robot-human pairs end a moving cycle closer than the widest slow-down distance (the robot's fastest planned
move, a red semaphore): a pair farther away than that cannot change a speed scale or a verdict, so those are
the pairs that a bound could spare an exact distance.

With ``--old-python`` (an interpreter whose ``fatigue_auction`` is another checkout, e.g. main's), the same
episodes run in child processes of that interpreter and of this one alternately (old, new, old, new, ...) so
that a busy machine slows both alike; reported: each code's median, the per-pair ratios old/new and whether
the two wrote the same ``cycles`` table (a digest of every column). The script imports only what both codes
have. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from contextlib import contextmanager

EPISODES = {  # label -> (scenario, cycles, seed)
    "shift_1h": ("shift", 36_000, 11),
    "study": (None, 2500, 3),
}
# (module, owner, attribute, part) of the moving step's parts; a missing one (another code) is left out.
PARTS = (
    ("fatigue_auction.twin.cell.core", None, "sweep_robot", "sweeps"),
    ("fatigue_auction.twin.cell.core", None, "sweep_human", "sweeps"),
    ("fatigue_auction.twin.cell.core", None, "speed_scale", "speed_scales"),
    ("fatigue_auction.twin.cell.separation", "Separation", "robot_batch", "pose_batches"),
    ("fatigue_auction.twin.cell.separation", "Separation", "human_batch", "pose_batches"),
    ("fatigue_auction.twin.distance", "DistanceMonitor", "bounds", "capsule_bounds"),
    ("fatigue_auction.twin.distance", "DistanceMonitor", "_query", "pybullet_queries"),
    ("fatigue_auction.twin.cell.scene", "Scene", "show_robot", "pybullet_poses"),
    ("fatigue_auction.twin.cell.scene", "Scene", "show_human", "pybullet_poses"),
)


@contextmanager
def clocked(totals: dict[str, float], counts: dict[str, int]):
    """Process CPU seconds of the cell's moving steps (and of their parts) into ``totals``; still steps apart."""
    import importlib

    from fatigue_auction.twin.cell.core import Cell

    parts = collections.Counter()
    restore = []
    for module, owner, attr, part in PARTS:
        try:
            holder = importlib.import_module(module)
            holder = getattr(holder, owner) if owner else holder
            f = getattr(holder, attr)
        except (ImportError, AttributeError):
            continue

        def timed(*a, _f=f, _part=part, **k):
            t0 = time.process_time()
            try:
                return _f(*a, **k)
            finally:
                parts[_part] += time.process_time() - t0

        restore.append((holder, attr, f))
        setattr(holder, attr, timed)
    advance = Cell.advance
    widest: dict[int, list[float]] = {}  # per cell: each robot's widest slow-down distance

    def close_pairs(cell) -> int:
        from fatigue_auction.twin.safety import slowdown_distance, stop_distance

        if id(cell) not in widest:
            p = cell.safety
            peaks = [max(m.peak_speed for m in arm.motions.values()) for arm in cell._arms]
            widest[id(cell)] = [slowdown_distance(stop_distance(v, p), "red", p) for v in peaks]
        return sum(d < t for row, t in zip(cell.separation.last, widest[id(cell)], strict=True) for d in row)

    def timed_advance(self, h, **kw):
        before, t0 = self.still_steps_taken, time.process_time()
        mark = dict(parts)
        obs = advance(self, h, **kw)
        dt = time.process_time() - t0
        if self.still_steps_taken > before:  # a still step: its parts are not the moving step's
            for k in parts:
                parts[k] = mark.get(k, 0.0)
        else:
            totals["moving"] += dt
            counts["moving"] += 1
            close = close_pairs(self)
            counts["pairs"] += self.n_robots * self.n_humans
            counts["close_pairs"] += close
            counts["no_close_pair"] += close == 0
        return obs

    Cell.advance = timed_advance
    try:
        yield parts
    finally:
        Cell.advance = advance
        for holder, attr, f in restore:
            setattr(holder, attr, f)


def child() -> dict:
    """Run the episodes in this interpreter: us per moving cycle, parts, the cycles table's digest."""
    import numpy as np

    from fatigue_auction.twin.master import Episode, EpisodeOptions
    from fatigue_auction.twin.scenario import load_scenario

    out = {}
    for label, (name, cycles, seed) in EPISODES.items():
        scenario = load_scenario(name) if name else load_scenario()
        options = dict(method="paper", seed=seed, cycles=cycles, oracle="off")
        Episode(scenario, EpisodeOptions(**options | {"cycles": 600})).run()  # warm: numba, the moves planned
        totals, counts = collections.Counter(), collections.Counter()
        with clocked(totals, counts) as parts:
            log = Episode(scenario, EpisodeOptions(**options)).run()
        digest = hashlib.sha256()
        for column, column_values in sorted(log.columns.items()):
            values = np.asarray(column_values)
            # (an object column's bytes would be its pointers: its strings are digested instead)
            data = "\0".join(map(str, values)).encode() if values.dtype == object else values.tobytes()
            digest.update(column.encode() + data)
        n = counts["moving"]
        out[label] = {
            "us_per_moving_cycle": round(totals["moving"] / n * 1e6, 1),
            "moving_cycles": n,
            "parts_us": {k: round(v / n * 1e6, 1) for k, v in sorted(parts.items())},
            "close_pairs_pct": round(100 * counts["close_pairs"] / counts["pairs"], 1),
            "cycles_without_close_pair_pct": round(100 * counts["no_close_pair"] / n, 1),
            "cycles_digest": digest.hexdigest()[:16],
        }
    return out


def run_child(python: str) -> dict:
    done = subprocess.run(
        [python, os.path.abspath(__file__), "--child"], capture_output=True, text=True, check=True, cwd="/"
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", action="store_true", help="run the episodes here and print one JSON line")
    parser.add_argument("--old-python", help="interpreter of the code to compare with (its own fatigue_auction)")
    parser.add_argument("--pairs", type=int, default=2, help="old/new pairs, run alternately")
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child()))
        return
    if not args.old_python:
        result = child()
        for label, row in result.items():
            print(f"{label:9s} {row['us_per_moving_cycle']:9.1f} us per moving cycle ({row['moving_cycles']} cycles)")
        print(json.dumps(result))
        return
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(args.pairs):
        runs["old"].append(run_child(args.old_python))
        runs["new"].append(run_child(sys.executable))
    result = {}
    for label in EPISODES:
        old = [r[label]["us_per_moving_cycle"] for r in runs["old"]]
        new = [r[label]["us_per_moving_cycle"] for r in runs["new"]]
        ratios = [o / n for o, n in zip(old, new, strict=True)]
        same = {r[label]["cycles_digest"] for r in runs["old"] + runs["new"]}
        result[label] = {
            "old_us": statistics.median(old),
            "new_us": statistics.median(new),
            "old_over_new": round(statistics.median(ratios), 2),
            "ratio_range": [round(min(ratios), 2), round(max(ratios), 2)],
            "same_cycles_table": len(same) == 1,
            "old_parts_us": runs["old"][0][label]["parts_us"],
            "new_parts_us": runs["new"][0][label]["parts_us"],
            "close_pairs_pct": runs["new"][0][label].get("close_pairs_pct"),
            "cycles_without_close_pair_pct": runs["new"][0][label].get("cycles_without_close_pair_pct"),
        }
        print(
            f"{label:9s} old {result[label]['old_us']:8.1f} us, new {result[label]['new_us']:8.1f} us per moving "
            f"cycle: {result[label]['old_over_new']}x ({ratios}), same cycles table: {len(same) == 1}"
        )
    print(json.dumps(result | {"load": os.getloadavg()[0], "pairs": args.pairs}))


if __name__ == "__main__":
    main()
