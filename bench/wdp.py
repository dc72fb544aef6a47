"""Winner-determination benchmark: greedy, local search, the highspy oracle and the cvxpy model.

    python bench/wdp.py            # full run (a few minutes)
    python bench/wdp.py --quick    # fewer instances, for a smoke test

Instances: Sandholm's "random" set packing (bundles of 1..5 uniformly drawn tasks, price U(0, 1)) and
CATS-style "regions" (bundles capped at 5 goods) at 20x200, 100x1000, 1000x10000 (tasks x bids), the CATS
"paths", "scheduling" and "matching" distributions (defaults) at 20x200 and 100x1000; plus
co-simulation-shaped rounds (2-10 tasks, 5-60 bids, two agents with a 25 s horizon) for the oracle's
small-instance path and its option study. Timings are medians; the machine's other load shows in them.
Targets: paper greedy <= 50 us at 20x200 and <= 1 ms at 1000x10000; oracle <= 3 ms median at 20x200;
highspy >= 5x faster than cvxpy build+solve at 20x200; lp_greedy (timed on instances met for the first
time) at 100x1000 < 1/10 of the oracle's median on the same instances. Also ``HighsOracle.check`` (the
master's per-round call) on sequences of small rounds sharing a structure, with and without the compiled
branch and bound (``check_us``; also with ties left to the branch and bound). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, warm_up
from fatigue_auction.allocators.distributions import DISTRIBUTIONS, regions
from fatigue_auction.allocators.generators import cell_instance, random_instance
from fatigue_auction.oracle import OPTIMAL, HighsOracle, cvxpy_solve
from fatigue_auction.oracle.branch_bound import EnumerationLimits
from fatigue_auction.oracle.highs import FAST_OPTIONS

SIZES = [(20, 200), (100, 1000), (1000, 10000)]
ORACLE_SIZES = {(20, 200), (100, 1000)}
# The CATS distributions added with lp_greedy, at the sizes the oracle solves.
NEW_KINDS = ("paths", "scheduling", "matching")
NEW_SIZES = [(20, 200), (100, 1000)]
ORACLE_LIMIT_S = 20.0


def per_call_us(f, inst, repeat: int) -> float:
    f(inst)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(inst)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def cold_us(f, insts, passes: int = 3) -> list[float]:
    """Per-call time of ``f`` on instances met for the first time, as on a new CATS instance: a one-bid instance
    runs in between, so no timed call follows a call on the same instance (lp_greedy keeps nothing between
    calls; this keeps the measurement honest should it ever cache by structure)."""
    other = WDPInstance.from_bids(1, [(0, [0], 1.0)])
    times = []
    for _ in range(passes):
        for inst in insts:
            f(other)
            t0 = time.perf_counter()
            f(inst)
            times.append(time.perf_counter() - t0)
    return [t * 1e6 for t in times]


def make(kind: str, n: int, m: int, rng: np.random.Generator):
    if kind == "random":
        return random_instance(n, m, rng)
    if kind == "regions":
        return regions(n, m, rng, max_bundle=5).instance
    return DISTRIBUTIONS[kind](n, m, rng).instance  # the CATS defaults, uncapped


# name: (HiGHS options, warm start from local search); the last line is HighsOracle()'s default.
VARIANTS: dict[str, tuple[dict, bool]] = {
    "defaults": ({}, False),
    "presolve off, FJ off": ({"presolve": "off", "mip_heuristic_run_feasibility_jump": False}, False),
    "threads 1": ({"threads": 1}, False),
    "FAST_OPTIONS": (FAST_OPTIONS, False),
    "FAST + symmetry off": ({**FAST_OPTIONS, "mip_detect_symmetry": False}, False),
    "FAST + heuristic effort 0": ({**FAST_OPTIONS, "mip_heuristic_effort": 0.0}, False),
    "FAST + warm start": (FAST_OPTIONS, True),
}


def small_rounds(seed: int, count: int):
    rng = np.random.default_rng(seed)
    return [
        cell_instance(int(rng.integers(2, 11)), int(rng.integers(5, 61)), rng, xor=bool(rng.integers(2)))
        for _ in range(count)
    ]


def study_variant(name: str, seed: int, count: int) -> None:
    """Child process: one option set on the small rounds. HiGHS sizes its worker pool once per process, so
    each variant gets a fresh process; the first solve (pool start-up) is not counted."""
    insts = small_rounds(seed, count)
    options, warm = VARIANTS[name]
    orc = HighsOracle(options=options, warm_start=warm)
    orc.solve(insts[0])
    res = [orc.solve(i) for i in insts]
    assert all(r.status == OPTIMAL for r in res)
    print(json.dumps({"ms": [r.ms for r in res], "optima": [r.objective for r in res]}))


def round_sequences(seed: int, count: int, repeats: int = 10) -> list:
    """Co-simulation-like sequences: a structure (2-7 tasks, 2-16 bids) kept for ``repeats`` rounds while
    values, durations and capacities drift, as the master's consecutive rounds do (95 % of them share the
    previous round's structure on the default scenario)."""
    from fatigue_auction.allocators import WDPInstance

    rng = np.random.default_rng(seed)

    def drift(a: np.ndarray) -> np.ndarray:
        return a * rng.uniform(0.95, 1.05, a.size)

    out = []
    for _ in range(max(1, count // repeats)):
        base = cell_instance(int(rng.integers(2, 8)), int(rng.integers(2, 17)), rng, xor=bool(rng.integers(2)))
        for _ in range(repeats):
            out.append(
                WDPInstance(
                    base.n_tasks,
                    base.n_agents,
                    base.bid_agent,
                    base.bid_ptr,
                    base.bid_tasks,
                    drift(base.values),
                    drift(base.durations),
                    drift(base.capacities),
                    base.xor_group,
                )
            )
    return out


def check_study(seed: int, count: int) -> dict[str, dict]:
    """HighsOracle.check per round (the master's call): default (branch and bound, ties to HiGHS's MIP), ties
    kept by the branch and bound, and no branch and bound."""
    rounds = round_sequences(seed, count)
    incumbents = [ALLOCATORS["local_search"](i).winners for i in rounds]
    out = {}
    for label, limits in (
        ("enumeration", EnumerationLimits()),
        ("ties kept", EnumerationLimits(tie_tol=0.0)),
        ("HiGHS MIP only", EnumerationLimits(max_bids=0)),
    ):
        oracle = HighsOracle(enumeration=limits)
        for inst, inc in zip(rounds[:20], incumbents[:20], strict=True):
            oracle.check(inst, inc)  # load compiled code, start HiGHS
        oracle = HighsOracle(enumeration=limits)
        by_cert: dict[str, list[float]] = {}
        for inst, inc in zip(rounds, incumbents, strict=True):
            t0 = time.perf_counter()
            result, _ = oracle.check(inst, inc)
            by_cert.setdefault(result.certificate, []).append((time.perf_counter() - t0) * 1e6)
        every = [t for v in by_cert.values() for t in v]
        out[label] = {
            "mean_us": float(np.mean(every)),
            **{f"{c}_median_us": float(np.median(v)) for c, v in sorted(by_cert.items())},
            **{f"{c}_share": len(v) / len(every) for c, v in sorted(by_cert.items())},
        }
    return out


def option_study(seed: int, count: int) -> dict[str, dict]:
    raw = {}
    for name in VARIANTS:
        proc = subprocess.run(
            [sys.executable, __file__, "--study-variant", name, "--seed", str(seed), "--count", str(count)],
            capture_output=True,
            text=True,
            check=True,
        )
        raw[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    ref = np.array(raw["defaults"]["optima"])
    return {
        name: {
            "median_ms": float(np.median(r["ms"])),
            "p90_ms": float(np.percentile(r["ms"], 90)),
            "same_optimum": bool(np.allclose(r["optima"], ref, rtol=1e-9, atol=1e-9)),
        }
        for name, r in raw.items()
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--study-variant", help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, default=400, help=argparse.SUPPRESS)
    args = ap.parse_args()
    n_small = 60 if args.quick else args.count
    if args.study_variant:
        return study_variant(args.study_variant, args.seed, args.count)
    rng = np.random.default_rng(args.seed)
    warm_up()
    counts = {(20, 200): 30, (100, 1000): 6, (1000, 10000): 3}
    if args.quick:
        counts = {(20, 200): 5, (100, 1000): 2, (1000, 10000): 1}
    repeat = {(20, 200): 200, (100, 1000): 50, (1000, 10000): 20}
    out = {k: {} for k in ("greedy_us", "los_us", "local_search_us", "lp_greedy_us", "oracle_ms", "cvxpy_ms")}
    lp_vs_oracle: dict[str, tuple[list[float], list[float]]] = {}  # 100x1000: (lp_greedy ms, oracle ms)
    ratios = {name: [] for name in ALLOCATORS}
    oracle = HighsOracle(time_limit=ORACLE_LIMIT_S)
    print(
        f"{'instances':<22} {'n':>3} {'paper us':>9} {'los us':>9} {'LS us':>10} {'LP us':>10} {'oracle ms':>10} "
        f"{'cvxpy ms':>9} {'solved':>6} " + " ".join(f"{n + ' med/min':>19}" for n in ALLOCATORS)
    )
    for kind in ("random", "regions", *NEW_KINDS):
        for n, m in SIZES if kind in ("random", "regions") else NEW_SIZES:
            key = f"{n}x{m}" if kind == "random" else f"{kind}-{n}x{m}"
            insts = [make(kind, n, m, rng) for _ in range(counts[(n, m)])]
            g = [per_call_us(ALLOCATORS["paper"], i, repeat[(n, m)]) for i in insts]
            lo = [per_call_us(ALLOCATORS["los"], i, repeat[(n, m)]) for i in insts]
            ls = [per_call_us(ALLOCATORS["local_search"], i, max(3, repeat[(n, m)] // 10)) for i in insts]
            out["greedy_us"][key] = float(np.median(g))
            out["los_us"][key] = float(np.median(lo))
            lp = cold_us(ALLOCATORS["lp_greedy"], insts)
            out["local_search_us"][key] = float(np.median(ls))
            out["lp_greedy_us"][key] = float(np.median(lp))
            orc_ms, cvx_ms, rows = [], [], {name: [] for name in ALLOCATORS}
            every_ms = []
            solved = 0
            if (n, m) in ORACLE_SIZES:
                for inst in insts:
                    r = oracle.solve(inst)
                    every_ms.append(r.ms)
                    if r.status != OPTIMAL:
                        continue
                    solved += 1
                    orc_ms.append(r.ms)
                    if (n, m) == (20, 200):
                        c = cvxpy_solve(inst)
                        assert c.status == OPTIMAL and abs(c.objective - r.objective) <= 1e-9 * max(1, r.objective)
                        cvx_ms.append(c.ms)
                    for name, allocate in ALLOCATORS.items():
                        rows[name].append(allocate(inst).welfare / r.objective)
                        ratios[name].append(rows[name][-1])
                if (n, m) == (100, 1000):
                    lp_vs_oracle[kind] = ([t / 1e3 for t in lp], every_ms)
                if orc_ms:
                    out["oracle_ms"][key] = float(np.median(orc_ms))
                if cvx_ms:
                    out["cvxpy_ms"][key] = float(np.median(cvx_ms))

            def fmt(v: list[float]) -> str:
                return f"{np.median(v):.3f}/{min(v):.3f}" if v else "-"

            print(
                f"{kind + ' ' + key.split('-')[-1]:<22} {len(insts):>3} {np.median(g):>9.1f} {np.median(lo):>9.1f} "
                f"{np.median(ls):>10.1f} {np.median(lp):>10.1f} {np.median(orc_ms) if orc_ms else float('nan'):>10.2f} "
                f"{np.median(cvx_ms) if cvx_ms else float('nan'):>9.2f} {solved:>6} "
                + " ".join(f"{fmt(rows[name]):>19}" for name in ALLOCATORS)
            )

    # Target: lp_greedy at 100x1000 below a tenth of the oracle's median (all its solves, time limits included).
    print("\nlp_greedy against the exact oracle at 100x1000, same instances (median ms)")
    lp_share = {}
    for kind, (lp_ms, orc) in lp_vs_oracle.items():
        lp_share[kind] = float(np.median(lp_ms) / np.median(orc))
        print(
            f"{kind:<12} lp_greedy {np.median(lp_ms):8.2f}  oracle {np.median(orc):9.2f}  ratio {lp_share[kind]:.3f}  "
            f"{'< 1/10: yes' if lp_share[kind] < 0.1 else '< 1/10: NO'}"
        )
    pooled_lp = [t for lp_ms, _ in lp_vs_oracle.values() for t in lp_ms]
    pooled_orc = [t for _, orc in lp_vs_oracle.values() for t in orc]
    lp_share["all"] = float(np.median(pooled_lp) / np.median(pooled_orc))
    print(
        f"{'all':<12} lp_greedy {np.median(pooled_lp):8.2f}  oracle {np.median(pooled_orc):9.2f}  ratio "
        f"{lp_share['all']:.3f}  {'< 1/10: yes' if lp_share['all'] < 0.1 else '< 1/10: NO'}"
    )

    # The co-simulation's rounds: small, with capacities; the path the master calls ~25,000 times an episode.
    small = small_rounds(args.seed, n_small)
    study = option_study(args.seed, n_small)
    print(f"\nsmall rounds ({len(small)}: 2-10 tasks, 5-60 bids, 2 agents, capacities, some xor)")
    print(f"{'HiGHS options':<26} {'median ms':>10} {'p90 ms':>8} {'same optimum as defaults':>25}")
    for name, s in study.items():
        print(f"{name:<26} {s['median_ms']:>10.2f} {s['p90_ms']:>8.2f} {s['same_optimum']!s:>25}")
    small_ratios = {name: [] for name in ALLOCATORS}
    fast = HighsOracle()
    for inst in small:
        opt = fast.solve(inst).objective
        for name, allocate in ALLOCATORS.items():
            small_ratios[name].append(allocate(inst).welfare / opt)
    print(f"{'allocator on small rounds':<26} {'median':>8} {'min':>8} {'share >= 1-1/e':>15}")
    for name, v in small_ratios.items():
        print(f"{name:<26} {np.median(v):>8.3f} {min(v):>8.3f} {np.mean(np.array(v) >= 1 - 1 / np.e):>15.3f}")

    checks = check_study(args.seed, 10 * n_small)
    print(f"\nHighsOracle.check on {10 * n_small} rounds in sequences of 10 with one structure")
    for label, c in checks.items():
        print(f"{label:<16} " + "  ".join(f"{k} {v:.1f}" if k.endswith("us") else f"{k} {v:.2f}" for k, v in c.items()))

    speedup = out["cvxpy_ms"].get("20x200", float("nan")) / out["oracle_ms"].get("20x200", float("nan"))
    result = {
        **out,
        "ratio_median": {k: float(np.median(v)) for k, v in ratios.items()},
        "ratio_min": {k: float(min(v)) for k, v in ratios.items()},
        "cvxpy_over_highs_20x200": float(speedup),
        "lp_greedy_over_oracle_100x1000": lp_share,
        "oracle_small_ms": {name: s["median_ms"] for name, s in study.items()},
        "small_ratio_median": {k: float(np.median(v)) for k, v in small_ratios.items()},
        "small_ratio_min": {k: float(min(v)) for k, v in small_ratios.items()},
        "check_us": checks,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
