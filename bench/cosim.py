"""Benchmark: the whole co-simulation loop on the default scenario (the study's, 1 human, 1 robot).

Measures simulated seconds per wall second on one core (real-time factor) with the oracle every auction
round and with it off, and the cost per cycle split into FMU, cell, bidding, allocator, oracle and logging,
in the steady state of a campaign worker (a full warm-up episode first: numba, FMU build, IK and the robot's
moves, which a worker plans once). The study's campaign (2 methods x 1000 episodes x 2500 cycles, oracle every
round) is projected twice: from the single-episode wall times divided over all cores, and from a real small
campaign (``--campaign-episodes`` per method, process pool over all cores, Parquet written), whose wall time
includes the workers' start-up and so overstates a long campaign a little. The key
``campaign_minutes_paper_scale`` is the larger of the two. Targets: rtf_oracle >= 150, rtf_no_oracle >= 500,
paper-scale campaign <= 30 minutes on 2 cores. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import tempfile
import time

import numpy as np

from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign.engine import plan_campaign, run_campaign
from fatigue_auction.validation.campaign.episode import episode_config, episode_output, run_episode

BENCH_KEY = secrets.token_bytes(32)  # the benchmark's results are thrown away: any key will do

PAPER_EPISODES, PAPER_CYCLES = 1000, 2500


def timed_episode(method: str, oracle: str, cycles: int, seed: int) -> tuple[float, Episode, object]:
    ep = Episode(load_scenario(), EpisodeOptions(method=method, seed=seed, cycles=cycles, oracle=oracle))
    t0 = time.perf_counter()
    log = ep.run()
    episode_output(log, ep.h, ep.scenario, BENCH_KEY)  # building the result tables is part of an episode's cost
    return time.perf_counter() - t0, ep, log


def timed_campaign(episodes: int, cycles: int, workers: int) -> float:
    """Wall seconds of a real campaign (baseline and paper, oracle every round) on ``workers`` processes."""
    config = episode_config(load_scenario(), {"cycles": cycles, "oracle": "highs"}, BENCH_KEY)
    specs = plan_campaign(["baseline", "paper"], episodes, 7, config)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        result = run_campaign(run_episode, specs, out, workers=workers, progress=False)
        wall = time.perf_counter() - t0
    if result.failed:
        raise RuntimeError(f"benchmark campaign: {len(result.failed)} episodes failed")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=PAPER_CYCLES)
    parser.add_argument("--repeats", type=int, default=3, help="episodes per setting (median taken)")
    parser.add_argument("--campaign-episodes", type=int, default=6, help="episodes per method of the real campaign")
    args = parser.parse_args()
    timed_episode("paper", "highs", args.cycles, 0)  # a worker's steady state: caches warm, moves planned

    rows, parts = {}, {}
    for label, method, oracle in (
        ("paper, oracle every round", "paper", "highs"),
        ("paper, oracle off", "paper", "off"),
        ("baseline", "baseline", "off"),
    ):
        walls = []
        for seed in range(args.repeats):
            wall, ep, log = timed_episode(method, oracle, args.cycles, seed + 1)
            walls.append(wall)
            if seed == 0:
                parts[label] = {k: float(np.mean(v)) for k, v in log.timings.items()}
                rounds = log.n_rounds
        wall = float(np.median(walls))
        rows[label] = (wall, args.cycles * ep.h / wall, rounds)

    cores = os.cpu_count() or 1
    per_pair = rows["paper, oracle every round"][0] + rows["baseline"][0]
    scale = PAPER_EPISODES * (PAPER_CYCLES / args.cycles) / 60.0
    projected_min = scale * per_pair / cores
    campaign_s = timed_campaign(args.campaign_episodes, args.cycles, cores)
    measured_min = scale * campaign_s / args.campaign_episodes
    campaign_min = max(projected_min, measured_min)

    print(f"{'setting':30s} {'wall s':>8s} {'RTF':>8s} {'rounds':>7s}")
    for label, (wall, rtf, rounds) in rows.items():
        print(f"{label:30s} {wall:8.2f} {rtf:8.1f} {rounds:7d}")
    print("\nmean microseconds per cycle, by part:")
    names = list(next(iter(parts.values())))
    print(f"{'part':22s}" + "".join(f"{label[:26]:>28s}" for label in parts))
    for name in names:
        print(f"{name:22s}" + "".join(f"{parts[label][name]:28.1f}" for label in parts))
    print(
        f"\nprojected study campaign (2 x {PAPER_EPISODES} x {PAPER_CYCLES} cycles, oracle every round, "
        f"{cores} cores): {projected_min:.1f} min from the episodes above, {measured_min:.1f} min from a real "
        f"campaign of 2 x {args.campaign_episodes} episodes ({campaign_s:.1f} s, start-up included)"
    )
    oracle_parts = parts["paper, oracle every round"]
    print(
        json.dumps(
            {
                "rtf_oracle": round(rows["paper, oracle every round"][1], 1),
                "rtf_no_oracle": round(rows["paper, oracle off"][1], 1),
                "rtf_baseline": round(rows["baseline"][1], 1),
                "cycle_us": {k: round(v, 1) for k, v in oracle_parts.items()}
                | {"total": round(sum(oracle_parts.values()), 1)},
                "campaign_minutes_paper_scale": round(campaign_min, 1),
                "campaign_minutes_projected": round(projected_min, 1),
                "campaign_minutes_measured": round(measured_min, 1),
                "cycles": args.cycles,
            }
        )
    )


if __name__ == "__main__":
    main()
