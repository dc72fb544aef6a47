"""The tables of this folder's README from campaigns' results (``fatigue-auction run ... --out DIR``): per layout
and method, the mean over the campaign's episodes of throughput, each robot's share of the tasks (alone and in
joint work), the fatigue figures, the shield's interventions and the collisions, read from the campaigns'
episode summaries (``summaries/``) and task tables.

    python docs/results/shift-layout/compare.py shared=RESULTS_A fasten_only=RESULTS_B
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pandas as pd

HEADER = (
    "layout",
    "method",
    "n",
    "tasks/h",
    "robot0 alone / jointly (% of tasks)",
    "robot1 alone / jointly (% of tasks)",
    "operators alone (% of tasks)",
    "peak fatigue",
    "time above red (%)",
    "time above the limit (%)",
    "interventions (% of proposals)",
    "mean queue",
    "collisions",
)


def per_episode(out: Path) -> pd.DataFrame:
    """One row per (method, episode) of the campaign in ``out``: its summary's figures and the task shares."""
    rows = []
    # Each finished episode's summary (written as it ends: a campaign still running gives those it has finished).
    for path in sorted(out.glob("summaries/method=*/episode=*.json")):
        record = json.loads(path.read_text())
        e = {"method": record["method"], "episode": record["episode"], **record["summary"]}
        table = out / "tasks" / f"method={e['method']}" / f"episode={e['episode']:05d}"
        who = pd.read_parquet(table)["agent_id"].astype(str)
        row = {k: e[k] for k in ("method", "episode", "tasks_per_hour", "peak_fatigue", "pct_time_above_red")}
        row |= {k: e[k] for k in ("time_above_limit_pct", "intervention_rate_pct", "mean_queue", "collisions")}
        for r in ("robot0", "robot1"):
            row[f"{r}_alone"] = 100.0 * (who == r).mean()
            row[f"{r}_joint"] = 100.0 * who.str.endswith("+" + r).mean()  # a joint task: "<operator>+robot<k>"
        row["humans_alone"] = 100.0 * (~who.str.contains("robot")).mean()
        rows.append(row)
    return pd.DataFrame(rows)


def table(layout: str, out: Path) -> list[str]:
    """The mean row of each method (collisions: the sum) over the campaign's episodes."""
    each = per_episode(out)
    lines = []
    for method, g in sorted(each.groupby("method"), key=lambda kv: str(kv[0])):
        m = g.mean(numeric_only=True)
        rate = m["intervention_rate_pct"]
        cells = [
            layout,
            str(method),
            str(len(g)),
            f"{m['tasks_per_hour']:.1f}",
            f"{m['robot0_alone']:.1f} / {m['robot0_joint']:.1f}",
            f"{m['robot1_alone']:.1f} / {m['robot1_joint']:.1f}",
            f"{m['humans_alone']:.1f}",
            f"{m['peak_fatigue']:.3f}",
            f"{m['pct_time_above_red']:.1f}",
            f"{m['time_above_limit_pct']:.1f}",
            "–" if math.isnan(rate) else f"{rate:.1f}",
            f"{m['mean_queue']:.1f}",
            str(int(g["collisions"].sum())),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str]) -> None:
    print("| " + " | ".join(HEADER) + " |")
    print("|" + "---|" * len(HEADER))
    for arg in argv:
        layout, _, out = arg.partition("=")
        for line in table(layout, Path(out)):
            print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
