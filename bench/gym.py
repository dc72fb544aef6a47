"""Benchmark: the Gymnasium environment's steps per second on the study cell and the shift cell.

One step is one bid picked (or the round closed) by a policy; the episode between rounds (FMUs, PyBullet cell,
arrivals, the oracle's check of every round) runs inside ``step``. Each cell runs one warm-up episode first
(numba, FMU build, the cell's planned moves), then ``--episodes`` timed episodes of ``--cycles`` cycles with the
``paper`` greedy as the policy and with a random policy; the time of the policies themselves is included.
Also reported: the same episodes run as a campaign method would (``Episode.run``), for the environment's
overhead. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fatigue_auction.gym import CellEnv, paper_policy, random_policy, run_policy
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario

CELLS = {"study": None, "shift": "shift"}


def measure(cell: str, cycles: int, episodes: int) -> dict[str, float]:
    scenario = load_scenario(CELLS[cell])
    env = CellEnv(scenario, cycles=cycles)
    run_policy(env, paper_policy, 0)  # warm-up
    out: dict[str, float] = {}
    for name, policy in (("paper", paper_policy), ("random", random_policy(np.random.default_rng(0)))):
        steps, rounds, t0 = 0, 0, time.perf_counter()
        for seed in range(1, episodes + 1):
            result = run_policy(env, policy, seed)
            steps += result["steps"]
            rounds += result["rounds"]
        wall = time.perf_counter() - t0
        out[f"{name}_steps_per_s"] = round(steps / wall, 1)
        out[f"{name}_rounds_per_s"] = round(rounds / wall, 1)
        out[f"{name}_steps"] = steps
        out[f"{name}_s_per_episode"] = round(wall / episodes, 3)
    env.close()
    t0 = time.perf_counter()
    for seed in range(1, episodes + 1):
        Episode(scenario, EpisodeOptions(method="paper", seed=seed, cycles=cycles)).run()
    out["campaign_method_s_per_episode"] = round((time.perf_counter() - t0) / episodes, 3)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cycles", type=int, default=1000, help="cycles per episode (default 1000: 100 s)")
    p.add_argument("--episodes", type=int, default=3, help="timed episodes per cell and policy (default 3)")
    args = p.parse_args()
    results = {}
    for cell in CELLS:
        results[cell] = measure(cell, args.cycles, args.episodes)
        print(cell, results[cell], flush=True)
    print(json.dumps({"cycles": args.cycles, "episodes": args.episodes, **results}))


if __name__ == "__main__":
    main()
