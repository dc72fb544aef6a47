"""Benchmark: what each of the cell's fast paths gains, replaying the cell commands of real episodes.

Records every ``Cell.advance`` call (step, commands, semaphore colours) of a few co-simulation episodes of
the study scenario and of a two-robot, two-human one, then times the cell alone over those recorded
cycles with all fast paths on, with each one off in turn, and with all off (:class:`FastPaths`). The
settings take turns within every run, so that a busy machine slows them alike; each setting's observations
are checked to be the same as with all fast paths on (but for the number of measurements made). Reported:
the median over the runs of the mean cycle (process CPU us) per setting and scenario, and each setting's
time over "all on" (a fast path's gain). Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import time
from collections.abc import Iterator

import numpy as np

from fatigue_auction.twin.cell import Cell, FastPaths
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import Scenario, load_scenario

TWO_BY_TWO = {
    "agents.robots": 2,
    "agents.humans": 2,
    "cell.robot_bases": [[0.0, 0.0, 0.75], [1.2, 0.0, 0.75]],
    "cell.human_starts": ["material_delivery", "packaging"],
}
SETTINGS = {
    "all_on": FastPaths(),
    "still_steps_off": FastPaths(still_steps=False),
    "still_pairs_off": FastPaths(still_pairs=False),
    "all_off": FastPaths.none(),
}
Calls = list[tuple[float, dict]]


@contextlib.contextmanager
def recording(calls: list[Calls]) -> Iterator[None]:
    """Every ``Cell.advance`` call while inside, appended to the episode's list (one list per reset)."""
    advance, reset = Cell.advance, Cell.reset

    def recorded_advance(self, h, **commands):
        calls[-1].append((h, commands))
        return advance(self, h, **commands)

    def recorded_reset(self, seed):
        calls.append([])
        return reset(self, seed)

    Cell.advance, Cell.reset = recorded_advance, recorded_reset
    try:
        yield
    finally:
        Cell.advance, Cell.reset = advance, reset


def record(scenario: Scenario, episodes: int, cycles: int, method: str) -> list[Calls]:
    """The cell calls of ``episodes`` episodes (seeds 0, 1, ...) of ``method``, oracle off."""
    calls: list[Calls] = []
    with recording(calls):
        for seed in range(episodes):
            Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, oracle="off")).run()
    return [c for c in calls if c]  # (a cell is reset once when it is built, before any episode)


def queries(cell: Cell) -> int:
    """PyBullet closest-point queries the cell's monitors have made."""
    return sum(cell.separation.monitor(i, j).queries for i in range(cell.n_robots) for j in range(cell.n_humans))


def replay(cell: Cell, episodes: list[Calls]) -> tuple[float, str, int]:
    """Process CPU seconds of the cell's steps over ``episodes`` (CPU, not wall: the machine may be shared),
    a digest of every observation (but the count of measurements made, which the fast paths save) and the
    exact queries made."""
    digest, cpu, asked = hashlib.sha256(), 0.0, queries(cell)
    for calls in episodes:
        cell.reset(0)
        t0 = time.process_time()
        observations = [cell.advance(h, **commands) for h, commands in calls]
        cpu += time.process_time() - t0
        for obs in observations:
            digest.update(repr(dataclasses.replace(obs, substeps_measured=0)).encode())
    return cpu, digest.hexdigest(), queries(cell) - asked


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3, help="recorded episodes per scenario")
    parser.add_argument("--cycles", type=int, default=2500, help="cycles per recorded episode")
    parser.add_argument("--runs", type=int, default=5, help="timed replays per setting (median taken)")
    parser.add_argument("--method", default="paper")
    args = parser.parse_args()
    scenarios = {"1x1": load_scenario(), "2x2": load_scenario().with_overrides(TWO_BY_TWO)}
    result: dict[str, dict[str, float]] = {}
    print(
        f"{'scenario':8s} {'setting':16s} {'cycles':>7s} {'median us/cycle':>16s} {'range':>16s} {'gain':>6s} "
        f"{'queries/cycle':>14s}"
    )
    for label, scenario in scenarios.items():
        episodes = record(scenario, args.episodes, args.cycles, args.method)
        n = sum(len(calls) for calls in episodes)
        cells = {name: Cell(scenario, fast_paths=fp) for name, fp in SETTINGS.items()}
        for cell in cells.values():
            cell.plan_moves()
            replay(cell, episodes[:1])  # warm: numba, the caches a campaign worker would have
        times: dict[str, list[float]] = {name: [] for name in SETTINGS}
        digests: dict[str, set[str]] = {name: set() for name in SETTINGS}
        asked: dict[str, int] = {}
        for _ in range(args.runs):
            for name, cell in cells.items():
                cpu, digest, asked[name] = replay(cell, episodes)
                times[name].append(cpu / n * 1e6)
                digests[name].add(digest)
        for cell in cells.values():
            cell.close()
        if any(d != digests["all_on"] for d in digests.values()) or len(digests["all_on"]) != 1:
            raise RuntimeError(f"{label}: a fast-path setting changed the observations")
        base = float(np.median(times["all_on"]))
        result[label] = {}
        for name, us in times.items():
            median = float(np.median(us))
            result[label][name] = round(median, 1)
            print(
                f"{label:8s} {name:16s} {n:7d} {median:16.1f} {min(us):7.1f}-{max(us):<8.1f} {median / base:6.2f} "
                f"{asked[name] / n:14.3f}"
            )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
