"""Benchmark: the exact oracle on logged shift rounds, the new path against today's, in the same run.

    python bench/oracle_rounds.py                      # runs the shift episodes itself (a few minutes)
    python bench/oracle_rounds.py --results DIR ...    # rounds of earlier runs (``fatigue-auction run``)

Without ``--results`` it runs one shift episode per set (``--hours``, default 1; the event engine, the oracle on
every round): ``nominal`` (``paper``, ``workflow.demand`` 1.0) and ``high`` (``paper+shield``, demand 1.5,
where the queue grows to hundreds of tasks and every round holds all of it). Each set is also replayed as
``high_window`` / ``nominal_window``: every round cut to the bids on its ``--window`` oldest tasks (smallest
workflow task ids), as a round of at most that many tasks would be.

Every round is checked as the master checks it for those methods: ``HighsOracle.check(instance, incumbent)``,
the incumbent the best of the greedy allocators the master runs on every round, the MIP's time limit the
scenario's (1 s), ties left to the solver (``EnumerationLimits(tie_tol=0.0)``: only the optimum's value is
logged):

- ``today``: the route before the Lagrangian search (``search=None``: LP, branch and bound up to 24 bids,
  HiGHS's MIP);
- ``new``: the default (the LP, then the Lagrangian search; HiGHS's MIP past its node limit);
- ``new_no_lp``: without the per-round LP (``lp_bound=False``): the Lagrangian bound first.

The three run on each round one after the other (their order rotating from round to round), so that a busy
machine slows them alike; a round's optima must agree (to 1e-9, relative) unless today's MIP stopped at its
time limit. Per set: median and 99th percentile of the per-round milliseconds, today's median and total over
the new ones, the certificates. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import glob
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, warm_up
from fatigue_auction.oracle import OPTIMAL, EnumerationLimits, HighsOracle
from fatigue_auction.twin.episode_config import EpisodeOptions, OracleConfig
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.methods import GREEDY
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign.episode import episode_output
from fatigue_auction.validation.campaign.results import write_parquet

KEY = bytes(32)  # the tables are read back and thrown away: any pseudonym key will do
COLUMNS = ["task_ids", "bid_agent", "bid_partner", "bid_ptr", "bid_tasks", "bid_values", "bid_durations", "capacities"]
SETS = {"nominal": ("paper", 1.0), "high": ("paper+shield", 1.5)}


def run_episode(out: Path, method: str, demand: float, hours: float, seed: int) -> Path:
    """One shift episode's rounds table, written as a campaign writes it."""
    scenario = load_scenario("shift").with_overrides({"workflow.demand": demand}, label=f"demand {demand}")
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=int(hours * 36_000), oracle_every=1))
    log = ep.run()
    tables = episode_output(log, ep.h, scenario, KEY).tables
    path = out / f"{method}-{demand}.parquet"
    write_parquet(tables["rounds"], path)
    return path


def logged_rounds(path: Path, window: int | None = None) -> list[WDPInstance]:
    """The rounds of a rounds table as instances; ``window``: only the bids on the round's ``window`` oldest
    tasks (renumbered)."""
    out = []
    for row in pq.read_table(path, columns=COLUMNS).to_pylist():
        ptr = np.asarray(row["bid_ptr"])
        tasks = np.asarray(row["bid_tasks"], dtype=np.int64)
        lead, partner = np.asarray(row["bid_agent"]), np.asarray(row["bid_partner"])
        keep = np.ones(lead.size, bool)
        n_tasks = len(row["task_ids"])
        if window is not None and n_tasks > window:
            oldest = np.argsort(np.asarray(row["task_ids"]), kind="stable")[:window]
            new_index = np.full(n_tasks, -1)
            new_index[np.sort(oldest)] = np.arange(window)
            tasks = new_index[tasks]
            keep = np.array([(tasks[ptr[j] : ptr[j + 1]] >= 0).all() for j in range(lead.size)], dtype=bool)
            n_tasks = window
        js = np.flatnonzero(keep)
        if js.size == 0:
            continue
        sizes = np.diff(ptr)[js]
        agent_sets = {}
        if (partner[js] >= 0).any():
            counts = 1 + (partner[js] >= 0)
            agent_sets["bid_agent_ptr"] = np.concatenate([[0], np.cumsum(counts)])
            pairs = zip(lead[js], partner[js], strict=True)
            agent_sets["bid_agents"] = [x for a, q in pairs for x in ((a, q) if q >= 0 else (a,))]
        out.append(
            WDPInstance(
                n_tasks=n_tasks,
                n_agents=len(row["capacities"]),
                bid_agent=lead[js],
                bid_ptr=np.concatenate([[0], np.cumsum(sizes)]),
                bid_tasks=np.concatenate([tasks[ptr[j] : ptr[j + 1]] for j in js]),
                values=np.asarray(row["bid_values"])[js],
                durations=np.asarray(row["bid_durations"])[js],
                capacities=row["capacities"],
                xor_group=np.full(js.size, -1),
                **agent_sets,
            )
        )
    return out


def replay(insts: list[WDPInstance], oracles: dict[str, HighsOracle]) -> dict:
    names = list(oracles)
    ms: dict[str, list[float]] = {n: [] for n in names}
    certificates: dict[str, dict[str, int]] = {n: {} for n in names}
    time_limited = 0
    for k, inst in enumerate(insts):
        incumbent = max((ALLOCATORS[g](inst) for g in GREEDY), key=lambda a: a.welfare).winners
        results = {}
        for name in names[k % len(names) :] + names[: k % len(names)]:
            t0 = time.perf_counter()
            result, _ = oracles[name].check(inst, incumbent)
            ms[name].append((time.perf_counter() - t0) * 1e3)
            results[name] = result
            certificates[name][result.certificate] = certificates[name].get(result.certificate, 0) + 1
        if results["today"].status != OPTIMAL:
            time_limited += 1  # the new path's optimum is at least as good: HiGHS's stopped on its time limit
            assert all(r.objective >= results["today"].objective - 1e-9 for r in results.values())
            continue
        for name, r in results.items():
            ref = results["today"].objective
            assert r.status == OPTIMAL and abs(r.objective - ref) <= 1e-9 * max(1.0, ref), (name, r, results)
    out: dict = {"rounds": len(insts), "max_bids": max(i.n_bids for i in insts), "today_time_limited": time_limited}
    for name in names:
        t = np.asarray(ms[name])
        out[name] = {"median_ms": round(float(np.median(t)), 4), "p99_ms": round(float(np.percentile(t, 99)), 3)}
        out[name]["total_s"] = round(float(t.sum()) / 1e3, 3)
        out[name]["certificates"] = certificates[name]
    for name in names[1:]:
        out[f"today_over_{name}_median"] = round(out["today"]["median_ms"] / out[name]["median_ms"], 1)
        out[f"today_over_{name}_total"] = round(out["today"]["total_s"] / out[name]["total_s"], 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", nargs="*", help="results directories (their rounds tables) instead of new runs")
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours per episode run here")
    ap.add_argument("--window", type=int, default=30, help="tasks per round in the *_window sets")
    ap.add_argument("--every", type=int, default=1, help="replay every n-th round only")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    warm_up()
    limit = load_scenario("shift").section("oracle", OracleConfig).time_limit_s
    # As the master builds it for the methods these rounds were logged with (paper, paper+shield): ties do not
    # matter, only the optimum's value is logged.
    ties = EnumerationLimits(tie_tol=0.0)
    oracles = {
        "today": HighsOracle(time_limit=limit, enumeration=ties, search=None),
        "new": HighsOracle(time_limit=limit, enumeration=ties),
        "new_no_lp": HighsOracle(time_limit=limit, enumeration=ties, lp_bound=False),
    }
    tables: dict[str, list[Path]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if a.results:
            for d in a.results:
                tables.setdefault(Path(d).name, []).extend(
                    Path(p) for p in glob.glob(f"{d}/rounds/**/*.parquet", recursive=True)
                )
        else:
            for name, (method, demand) in SETS.items():
                t0 = time.perf_counter()
                tables[name] = [run_episode(Path(tmp), method, demand, a.hours, a.seed)]
                print(
                    f"{name}: {method}, demand {demand}, {a.hours} h run in {time.perf_counter() - t0:.0f} s",
                    flush=True,
                )
        report = {}
        for name, paths in tables.items():
            for label, window in ((name, None), (f"{name}_window", a.window)):
                insts = [i for p in paths for i in logged_rounds(p, window)][:: a.every]
                report[label] = replay(insts, oracles)
                r = report[label]
                print(
                    f"{label}: {r['rounds']} rounds (up to {r['max_bids']} bids); "
                    + "; ".join(f"{n} median {r[n]['median_ms']} ms, p99 {r[n]['p99_ms']} ms" for n in oracles)
                    + f"; today / new: median x{r['today_over_new_median']}, total x{r['today_over_new_total']}",
                    flush=True,
                )
    report["machine"] = {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
