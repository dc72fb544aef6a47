"""Benchmark: the event engine against the fixed-step loop on shift-length episodes (one process, one core).

On the shift scenario (``twin/scenarios/shift.toml``: 3 operators, 2 robots, five stations with Poisson
arrivals, breaks) with the oracle on every auction and auctions on events, it measures:

- ``event_over_step``: wall time of ``--engine step`` over ``--engine event`` on the same 1-hour episode,
  the two run alternately (step, event, step, event, ...) so that a busy machine slows both alike; the
  median of the per-pair ratios and their range;
- ``study_event_over_step``: the same on the study's cell (1 human, 1 robot) with ``--cadence event``;
- ``shift_s``: wall seconds of one 8-hour shift-episode with the event engine;
- ``cycles_mb_per_shift``: the Parquet size of that episode's ``cycles`` table, written as a campaign writes it;
- the cost split per part for both engines (mean wall seconds per simulated hour): FMU, the cell's moving
  steps and its still ones (a still span counts as still), bidding, allocators, oracle, logging;
- ``pricing_ms``: the median and 99th percentile of a round's pricing (the ``bidding`` part of the cycles
  that held a round: bids, human predictions, the shield's look-ahead, the round's structure) over the shift;
- with ``--window N``: ``window_pricing_ms``, the same at ``workflow.demand = 1.5`` with ``paper+shield``,
  the oracle off, over ``--hours``, without and with ``[auction] window = N`` (run alternately), and the
  largest round of each;
- ``shield_models``: the cost of the shield's model under a 30 % parameter spread (``paper+shield``, the
  oracle off): per model (nominal, conservative, estimated: the particle filters), wall ms per auction round
  and per part (the filters' process and measurements are in ``fmu``, their look-ahead in ``bidding``), and
  the estimated shield's wall time over the nominal one's, the runs alternating (``--only shield-models``
  runs this part alone).

Every pair of runs writes the same episode tables (checked here too). Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fatigue_auction.twin.cell.core import Cell
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.campaign.episode import episode_output
from fatigue_auction.validation.campaign.results import is_wall_clock, write_parquet

KEY = bytes(32)  # the benchmark's tables are thrown away: any pseudonym key will do
HOUR = 36_000  # cycles at 10 Hz


@contextmanager
def cell_clock(into: dict[str, float]):
    """Wall seconds of the cell's steps, split into moving steps and still ones (still spans included)."""
    advance, skip = Cell.advance, Cell.skip_still

    def timed_advance(self, h, **kw):
        before, t0 = self.still_steps_taken, time.perf_counter()
        obs = advance(self, h, **kw)
        into["cell_still" if self.still_steps_taken > before else "cell_moving"] += time.perf_counter() - t0
        return obs

    def timed_skip(self, h, steps):
        t0 = time.perf_counter()
        obs = skip(self, h, steps)
        into["cell_still"] += time.perf_counter() - t0
        return obs

    Cell.advance, Cell.skip_still = timed_advance, timed_skip
    try:
        yield
    finally:
        Cell.advance, Cell.skip_still = advance, skip


def episode(
    scenario, engine: str, cycles: int, seed: int, method: str = "paper", oracle: str = "highs"
) -> tuple[float, dict[str, float], Episode, object]:
    """(wall seconds, seconds per part, the episode, its output)."""
    parts = {"cell_moving": 0.0, "cell_still": 0.0}
    ep = Episode(
        scenario,
        EpisodeOptions(
            method=method, seed=seed, cycles=cycles, cadence="event", engine=engine, oracle=oracle, oracle_every=1
        ),
    )
    with cell_clock(parts):
        t0 = time.perf_counter()
        log = ep.run()
        output = episode_output(log, ep.h, scenario, KEY)
        wall = time.perf_counter() - t0
    for part, us in log.timings.items():
        if part != "cell":  # measured apart, split by kind of step
            parts[part] = float(us.sum()) / 1e6
    return wall, parts, ep, output


def pricing_ms(ep: Episode) -> list[float]:
    """The median and 99th percentile of the episode's per-round pricing, in ms: the ``bidding`` part of each
    cycle that held a logged round."""
    rounds = np.asarray(ep.log.round_timings["cycle"], dtype=np.int64)
    per_round = np.asarray(ep.log.timings["bidding"])[rounds] / 1e3
    return [round(float(np.median(per_round)), 2), round(float(np.percentile(per_round, 99)), 2)]


def window_pricing(scenario, window: int, cycles: int, seed: int) -> dict:
    """Per-round pricing at 1.5x demand (``paper+shield``, the oracle off) without and with the window."""
    out = {}
    for size in (0, window):
        high = scenario.with_overrides({"workflow.demand": 1.5, "auction.window": size})
        _, _, ep, _ = episode(high, "event", cycles, seed, "paper+shield", "off")
        out["on" if size else "off"] = {"ms": pricing_ms(ep), "largest_round": max(ep.log.rounds["n_tasks"])}
    return out


def same_tables(a, b) -> bool:
    return all(a.tables[n].equals(b.tables[n]) for n in a.tables if not is_wall_clock(f"{n}/part-0.parquet"))


def compare(scenario, cycles: int, repeats: int, seed: int) -> dict:
    """Step and event engine alternately on one episode; the ratios and per-part costs per simulated hour."""
    ratios, walls, parts = [], {"step": [], "event": []}, {"step": [], "event": []}
    for _ in range(repeats):
        runs = {}
        for engine in ("step", "event"):
            wall, split, ep, output = episode(scenario, engine, cycles, seed)
            runs[engine] = output
            walls[engine].append(wall)
            parts[engine].append(split)
        if not same_tables(runs["step"], runs["event"]):
            raise RuntimeError("the two engines wrote different tables")
        ratios.append(walls["step"][-1] / walls["event"][-1])
    hours = cycles / HOUR
    split = {
        engine: {part: round(statistics.median(p[part] for p in runs_) / hours, 2) for part in runs_[0]}
        for engine, runs_ in parts.items()
    }
    return {
        "ratio": round(statistics.median(ratios), 2),
        "ratio_range": [round(min(ratios), 2), round(max(ratios), 2)],
        "step_s": round(statistics.median(walls["step"]), 2),
        "event_s": round(statistics.median(walls["event"]), 2),
        "spanned_pct": round(100 * ep.cycles_spanned / ep.cycles, 1),
        "s_per_hour_by_part": split,
    }


MODELS = ("nominal", "conservative", "estimated")


def shield_models(scenario, cycles: int, repeats: int, seed: int) -> dict:
    """paper+shield under a 30 % spread with each shield model, alternately: ms per round (whole episode and
    per part) and the estimated over the nominal wall time."""
    spread = scenario.with_overrides({"human.parameter_spread.cv": 0.3, "observation.rate_hz": 1.0})
    walls: dict[str, list[float]] = {m: [] for m in MODELS}
    per_round: dict[str, list[dict[str, float]]] = {m: [] for m in MODELS}
    rounds: dict[str, int] = {}
    for _ in range(repeats):
        for model in MODELS:
            ep = Episode(
                spread.with_overrides({"shield.model": model}),
                EpisodeOptions(method="paper+shield", seed=seed, cycles=cycles, cadence="event", oracle="off"),
            )
            t0 = time.perf_counter()
            log = ep.run()
            walls[model].append(time.perf_counter() - t0)
            rounds[model] = max(1, log.n_rounds)
            split = {part: float(us.sum()) / 1e3 / rounds[model] for part, us in log.timings.items()}
            per_round[model].append({"total": 1e3 * walls[model][-1] / rounds[model], **split})
    ratios = [e / n for e, n in zip(walls["estimated"], walls["nominal"], strict=True)]
    return {
        "rounds": rounds,
        "ms_per_round": {
            m: {part: round(statistics.median(r[part] for r in runs), 2) for part in runs[0]}
            for m, runs in per_round.items()
        },
        "estimated_over_nominal": round(statistics.median(ratios), 2),
        "estimated_over_nominal_range": [round(min(ratios), 2), round(max(ratios), 2)],
    }


def machine() -> str:
    cpu = (
        next(
            (
                line.split(":", 1)[1].strip()
                for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")
            ),
            platform.processor(),
        )
        if Path("/proc/cpuinfo").exists()
        else ""
    )
    return f"{platform.machine()} {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="shift", help="the shift cell (a bundled scenario or a TOML)")
    parser.add_argument("--repeats", type=int, default=3, help="step/event pairs per comparison")
    parser.add_argument("--hours", type=float, default=1.0, help="simulated hours of the compared episode")
    parser.add_argument("--shift-hours", type=float, default=8.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--window", type=int, default=0, help="also time rounds at 1.5x demand without and with this window"
    )
    parser.add_argument("--only", choices=["all", "shield-models"], default="all")
    parser.add_argument("--model-hours", type=float, default=0.25, help="simulated hours of the shield-model runs")
    args = parser.parse_args()
    shift, study = load_scenario(args.scenario), load_scenario()
    cycles = round(args.hours * HOUR)
    episode(shift, "event", 600, 0)  # warm-up: numba kernels, FMU build, the cell's IK and moves
    episode(study, "event", 600, 0)
    models = shield_models(shift, round(args.model_hours * HOUR), args.repeats, args.seed)
    print(f"machine: {machine()}")
    print(
        f"\nshield models under a 30 % spread ({args.scenario}, paper+shield, {args.model_hours:g} h, "
        f"{args.repeats} runs each, alternating): estimated / nominal wall {models['estimated_over_nominal']} "
        f"(range {models['estimated_over_nominal_range'][0]}-{models['estimated_over_nominal_range'][1]})"
    )
    for model, split in models["ms_per_round"].items():
        print(f"  {model:13s} {models['rounds'][model]:5d} rounds, ms per round: {split}")
    if args.only == "shield-models":
        print(json.dumps({"shield_models": models, "scenario": args.scenario, "machine": machine()}))
        return

    shift_cmp = compare(shift, cycles, args.repeats, args.seed)
    study_cmp = compare(study, cycles, args.repeats, args.seed)
    shift_wall, shift_parts, ep, output = episode(shift, "event", round(args.shift_hours * HOUR), args.seed)
    shift_pricing = pricing_ms(ep)
    windowed = window_pricing(shift, args.window, cycles, args.seed) if args.window else None
    with tempfile.TemporaryDirectory() as tmp:
        sizes = {}
        for name, table in output.tables.items():
            write_parquet(table, Path(tmp) / f"{name}.parquet")
            sizes[name] = round((Path(tmp) / f"{name}.parquet").stat().st_size / 1e6, 2)

    for label, c in ((f"{args.scenario}, {args.hours:g} h", shift_cmp), (f"study cell, {args.hours:g} h", study_cmp)):
        print(
            f"\n{label}: step {c['step_s']} s, event {c['event_s']} s, step/event {c['ratio']} "
            f"(range {c['ratio_range'][0]}-{c['ratio_range'][1]}, {args.repeats} pairs); "
            f"{c['spanned_pct']} % of cycles crossed in still spans"
        )
        print(f"  {'part (s per simulated hour)':30s} {'step':>8s} {'event':>8s}")
        by_part = c["s_per_hour_by_part"]
        for part in by_part["step"]:
            print(f"  {part:30s} {by_part['step'][part]:8.2f} {by_part['event'][part]:8.2f}")
    print(
        f"\none {args.shift_hours:g}-hour episode of {args.scenario}, event engine: {shift_wall:.1f} s "
        f"({ep.log.n_rounds} rounds, {100 * ep.cycles_spanned / ep.cycles:.1f} % of cycles spanned); "
        f"tables MB: {sizes}; pricing per round {shift_pricing[0]} ms median, {shift_pricing[1]} ms p99"
    )
    if windowed is not None:
        print(
            f"1.5x demand, paper+shield, {args.hours:g} h, pricing per round (median, p99 ms): without the window "
            f"{windowed['off']['ms']} (largest round {windowed['off']['largest_round']} tasks), with window = "
            f"{args.window} {windowed['on']['ms']} (largest {windowed['on']['largest_round']})"
        )
    print(
        json.dumps(
            {
                "event_over_step": shift_cmp["ratio"],
                "event_over_step_range": shift_cmp["ratio_range"],
                "study_event_over_step": study_cmp["ratio"],
                "study_event_over_step_range": study_cmp["ratio_range"],
                "shift_s": round(shift_wall, 1),
                "cycles_mb_per_shift": sizes["cycles"],
                "tables_mb_per_shift": sizes,
                "shift_parts_s": {k: round(v, 2) for k, v in shift_parts.items()},
                "pricing_ms": shift_pricing,
                "window": args.window,
                "window_pricing_ms": windowed,
                "parts_s_per_hour": {
                    "shift": shift_cmp["s_per_hour_by_part"],
                    "study": study_cmp["s_per_hour_by_part"],
                },
                "shield_models": models,
                "scenario": args.scenario,
                "hours": args.hours,
                "shift_hours": args.shift_hours,
                "machine": machine(),
            }
        )
    )


if __name__ == "__main__":
    main()
