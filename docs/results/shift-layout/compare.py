"""The table of this folder's README from two campaigns' results (``fatigue-auction run ... --out DIR``): per
layout and method, throughput, each robot's share of the tasks, the fatigue figures, the shield's interventions
and the collisions, read from the campaigns' summaries (``episodes.parquet``) and task tables.

    python docs/results/shift-layout/compare.py shared=RESULTS_A fasten_only=RESULTS_B
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

COLUMNS = (
    "layout | method | tasks/h | robot0 share (%) | robot1 share (%) | human-only share (%) | peak fatigue | "
    "time above red (%) | time above limit (%) | interventions (% of proposals) | mean queue | collisions"
)


def rows(layout: str, out: Path) -> list[str]:
    """One table row per (method, episode) of the campaign in ``out``."""
    episodes = pd.read_parquet(out / "episodes.parquet")
    tasks = pd.read_parquet(out / "tasks")
    lines = []
    for _, e in episodes.sort_values(["method", "episode"]).iterrows():
        done = tasks[(tasks["method"] == e["method"]) & (tasks["episode"] == e["episode"])]
        who = done["agent_id"].astype(str)
        # A joint task ("op-...+robot1") counts for its robot: the robot's arm was at it.
        share = {r: 100.0 * who.str.contains(rf"\b{r}\b").mean() for r in ("robot0", "robot1")}
        human_only = 100.0 * (~who.str.contains("robot")).mean()
        rate = e["intervention_rate_pct"]
        lines.append(
            f"| {layout} | {e['method']} | {e['tasks_per_hour']:.1f} | {share['robot0']:.1f} | {share['robot1']:.1f} | "
            f"{human_only:.1f} | {e['peak_fatigue']:.3f} | {e['pct_time_above_red']:.1f} | "
            f"{e['time_above_limit_pct']:.1f} | {'–' if pd.isna(rate) else f'{rate:.1f}'} | {e['mean_queue']:.1f} | "
            f"{int(e['collisions'])} |"
        )
    return lines


def main(argv: list[str]) -> None:
    print("| " + COLUMNS + " |")
    print("|" + "---|" * len(COLUMNS.split(" | ")))
    for arg in argv:
        layout, _, out = arg.partition("=")
        for line in rows(layout, Path(out)):
            print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
