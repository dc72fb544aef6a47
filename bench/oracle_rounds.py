"""Benchmark: the exact oracle's routes on logged shift rounds, side by side in the same run.

    python bench/oracle_rounds.py                         # runs the shift episodes itself (minutes)
    python bench/oracle_rounds.py --rounds FILE ...       # rounds tables (Parquet) written earlier
    python bench/oracle_rounds.py --results DIR ...       # rounds of earlier runs (``fatigue-auction run``)
    python bench/oracle_rounds.py --episode-with-oracle   # each set's episode with the oracle on every round

Without ``--rounds``/``--results`` it runs one shift episode per set (``--hours``, default 1; the event engine,
the oracle off: the rounds of ``paper`` and ``paper+shield`` do not depend on it) and keeps its rounds table in
``--keep`` when given: ``nominal`` (``paper``, ``workflow.demand`` 1.0) and ``high`` (``paper+shield``, demand
1.5, where the queue grows to hundreds of tasks and every round holds all of it). With ``--window N`` each set
is also replayed as ``*_window``: every round cut to the bids on its N oldest tasks (smallest workflow task
ids), as a round of at most that many tasks would be.

Every round is checked as the master checks it for those methods: ``HighsOracle.check(instance, incumbent)``,
the incumbent the best of the greedy allocators the master runs on every round, the MIP's time limit the
scenario's (1 s), ties left to the solver (``EnumerationLimits(tie_tol=0.0)``: only the optimum's value is
logged). The routes:

- ``mip``: HiGHS's MIP alone (warm-started with the incumbent, no LP first): the baseline;
- ``today``: main's route before the Lagrangian search (``search=None``: LP, branch and bound up to 24 bids,
  HiGHS's MIP);
- ``work_W`` for each ``--budgets`` W: the LP, then the Lagrangian search with a budget of W bid visits
  (``SearchLimits.max_work``), HiGHS's MIP past it; the default budget is among them;
- ``no_lp_W``: the same without the per-round LP (``lp_bound=False``), for the default budget.

``--episode-with-oracle`` instead runs each set's episode with the default oracle on every round, as a campaign
would, and reports its wall and CPU seconds, the oracle's median and 99th percentile milliseconds per round (the
``round_timings`` table), its total, the certificates and statuses of the ``rounds`` table.

The routes run on each round one after the other (their order rotating from round to round), so that a busy
machine slows them alike; a round's optima must agree (to 1e-9, relative) unless a MIP stopped at its time
limit. Per set and route: median and 99th percentile of the per-round milliseconds, the total, the
certificates and the rounds left at the time limit. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import glob
import json
import platform
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, warm_up
from fatigue_auction.oracle import OPTIMAL, EnumerationLimits, HighsOracle, SearchLimits
from fatigue_auction.oracle.lagrange import DEFAULT_WORK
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
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=int(hours * 36_000), oracle="off"))
    log = ep.run()
    tables = episode_output(log, ep.h, scenario, KEY).tables
    path = out / f"{method}-{demand}.parquet"
    write_parquet(tables["rounds"], path)
    return path


def episode_with_oracle(method: str, demand: float, hours: float, seed: int) -> dict:
    """One shift episode with the default oracle on every round: wall and CPU seconds and the oracle's figures."""
    scenario = load_scenario("shift").with_overrides({"workflow.demand": demand}, label=f"demand {demand}")
    t0, c0 = time.perf_counter(), time.process_time()
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=int(hours * 36_000), oracle_every=1))
    log = ep.run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tables = episode_output(log, ep.h, scenario, KEY).tables
    us = np.asarray(tables["round_timings"]["oracle_us"].to_pylist(), dtype=float)
    us = us[~np.isnan(us)]
    rounds = tables["rounds"]
    return {
        "method": method,
        "demand": demand,
        "hours": hours,
        "wall_s": round(wall, 1),
        "cpu_s": round(cpu, 1),
        "rounds": rounds.num_rows,
        "oracle_median_ms": round(float(np.median(us)) / 1e3, 3),
        "oracle_p99_ms": round(float(np.percentile(us, 99)) / 1e3, 3),
        "oracle_total_s": round(float(us.sum()) / 1e6, 1),
        "certificates": dict(Counter(rounds["certificate"].to_pylist())),
        "status": dict(Counter(rounds["status"].to_pylist())),
    }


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
    time_limited = dict.fromkeys(names, 0)
    for k, inst in enumerate(insts):
        incumbent = max((ALLOCATORS[g](inst) for g in GREEDY), key=lambda a: a.welfare).winners
        results = {}
        for name in names[k % len(names) :] + names[: k % len(names)]:
            t0 = time.perf_counter()
            if name == "mip":
                result = oracles[name].solve(inst, start=incumbent)
            else:
                result, _ = oracles[name].check(inst, incumbent)
            ms[name].append((time.perf_counter() - t0) * 1e3)
            results[name] = result
            certificates[name][result.certificate] = certificates[name].get(result.certificate, 0) + 1
            time_limited[name] += result.status != OPTIMAL
        proven = [r.objective for r in results.values() if r.status == OPTIMAL]
        for r in results.values():
            # Every proven optimum agrees; a MIP stopped at its time limit has one no better.
            ref = proven[0] if proven else r.objective
            tol = 1e-9 * max(1.0, abs(ref))
            assert (abs(r.objective - ref) <= tol) if r.status == OPTIMAL else (r.objective <= ref + tol), results
    out: dict = {"rounds": len(insts), "max_bids": max(i.n_bids for i in insts)}
    for name in names:
        t = np.asarray(ms[name])
        out[name] = {"median_ms": round(float(np.median(t)), 4), "p99_ms": round(float(np.percentile(t, 99)), 3)}
        out[name]["total_s"] = round(float(t.sum()) / 1e3, 3)
        out[name]["certificates"] = certificates[name]
        out[name]["time_limited"] = time_limited[name]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", nargs="*", help="rounds tables (Parquet files) instead of new runs")
    ap.add_argument("--results", nargs="*", help="results directories (their rounds tables) instead of new runs")
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours per episode run here")
    ap.add_argument("--keep", type=Path, help="directory to keep the rounds tables of the episodes run here")
    ap.add_argument("--window", type=int, help="also replay every round cut to its N oldest tasks")
    ap.add_argument("--every", type=int, default=1, help="replay every n-th round only")
    ap.add_argument("--budgets", type=int, nargs="*", default=[10_000, DEFAULT_WORK, 200_000])
    ap.add_argument("--no-today", action="store_true", help="leave main's route out (it is the slowest)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episode-with-oracle", action="store_true", help="time each set's episode, oracle on")
    a = ap.parse_args()
    warm_up()
    if a.episode_with_oracle:
        episodes = {
            name: episode_with_oracle(method, demand, a.hours, a.seed) for name, (method, demand) in SETS.items()
        }
        for name, figures in episodes.items():
            print(f"{name}: {figures}", flush=True)
        print(json.dumps(episodes))
        return
    limit = load_scenario("shift").section("oracle", OracleConfig).time_limit_s
    # As the master builds it for the methods these rounds were logged with (paper, paper+shield): ties do not
    # matter, only the optimum's value is logged.
    ties = EnumerationLimits(tie_tol=0.0)
    oracles = {"mip": HighsOracle(time_limit=limit, enumeration=ties, search=None)}
    if not a.no_today:
        oracles["today"] = HighsOracle(time_limit=limit, enumeration=ties, search=None)
    for w in sorted(set(a.budgets) | {DEFAULT_WORK}):
        oracles[f"work_{w}"] = HighsOracle(time_limit=limit, enumeration=ties, search=SearchLimits(max_work=w))
    oracles[f"no_lp_{DEFAULT_WORK}"] = HighsOracle(
        time_limit=limit, enumeration=ties, search=SearchLimits(max_work=DEFAULT_WORK), lp_bound=False
    )
    tables: dict[str, list[Path]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if a.rounds:
            for p in a.rounds:
                tables.setdefault(Path(p).stem, []).append(Path(p))
        elif a.results:
            for d in a.results:
                tables.setdefault(Path(d).name, []).extend(
                    Path(p) for p in glob.glob(f"{d}/rounds/**/*.parquet", recursive=True)
                )
        else:
            keep = a.keep or Path(tmp)
            keep.mkdir(parents=True, exist_ok=True)
            for name, (method, demand) in SETS.items():
                t0 = time.perf_counter()
                tables[name] = [run_episode(keep, method, demand, a.hours, a.seed)]
                print(
                    f"{name}: {method}, demand {demand}, {a.hours} h run in {time.perf_counter() - t0:.0f} s",
                    flush=True,
                )
        report = {}
        for name, paths in tables.items():
            windows = [(name, None)] + ([(f"{name}_window", a.window)] if a.window else [])
            for label, window in windows:
                insts = [i for p in paths for i in logged_rounds(p, window)][:: a.every]
                report[label] = replay(insts, oracles)
                r = report[label]
                print(
                    f"{label}: {r['rounds']} rounds (up to {r['max_bids']} bids); "
                    + "; ".join(
                        f"{n} median {r[n]['median_ms']} ms, p99 {r[n]['p99_ms']} ms, total {r[n]['total_s']} s"
                        for n in oracles
                    ),
                    flush=True,
                )
    report["machine"] = {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
