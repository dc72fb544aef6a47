"""``fatigue-auction run``: a co-simulation campaign, its Parquet results and a summary against the study."""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from fatigue_auction.twin.episode_config import EpisodeConfig
from fatigue_auction.twin.methods import METHODS, check_methods
from fatigue_auction.twin.scenario import Scenario, ScenarioError, load_scenario
from fatigue_auction.validation.campaign.compact import FORMS, FULL, TRACE_STEP_S
from fatigue_auction.validation.cli.cmd_fmu import add_fmu_options, fmu_options
from fatigue_auction.validation.cli.errors import UserError

DEFAULT_METHODS = ("baseline", "paper")
# The default campaign: the study's scenario at a size that finishes in a few minutes on a laptop.
DEFAULT_EPISODES = 20
DEFAULT_OUT = "results"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a co-simulation campaign (default: the study's scenario, small)")
    p.add_argument("scenario", nargs="?", help="scenario TOML laid over the study's defaults")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per method")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--cycles", type=int, help="cycles per episode (default: the scenario's episode.cycles)")
    length.add_argument(
        "--hours",
        type=float,
        help="simulated hours per episode, e.g. 8 for a shift (cycles = hours x 3600 x frequency)",
    )
    p.add_argument(
        "--methods",
        default=",".join(DEFAULT_METHODS),
        help=f"comma-separated, from {', '.join(METHODS)}, or a plugged allocator (module:function, or an "
        f"installed entry point's name); each also with +shield (the fatigue shield)",
    )
    p.add_argument("--seed", type=int, default=1, help="campaign seed (episode seeds derive from it)")
    p.add_argument("--out", default=DEFAULT_OUT, help="results directory (a rerun resumes it)")
    p.add_argument("--workers", type=int, help="parallel episode processes (default: the machine's cores)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port) to run on a cluster")
    p.add_argument("--oracle", choices=("highs", "cvxpy", "off"), default="highs")
    p.add_argument("--oracle-every", type=int, help="check every n-th auction round (default: scenario)")
    p.add_argument("--cadence", choices=("cycle", "event"), help="auction cadence (default: scenario)")
    p.add_argument(
        "--engine",
        choices=("step", "event"),
        help="step: visit every cycle; event: cross the still spans between events at once (the same "
        "files, faster; needs the event cadence). Default: event for the event cadence, else step",
    )
    p.add_argument("--fatigue-fmu", help="a third-party fatigue FMU (needs --fmu-map)")
    p.add_argument("--fmu-map", help="load=NAME,fatigue=NAME[,rest=NAME]: the FMU's variables")
    p.add_argument("--isolate-fmu", action="store_true", help="run each FMU in a child process")
    add_fmu_options(p)
    p.add_argument("--gui", action="store_true", help="show the cell (one worker)")
    p.add_argument(
        "--gui-speed",
        type=float,
        metavar="X",
        help="with --gui: play X times faster than real time (default 1; 0 or inf: as fast as possible)",
    )
    p.add_argument(
        "--results",
        choices=FORMS,
        default=FULL,
        help="full: every table; compact: the summaries, round statistics and fatigue traces at a "
        f"{TRACE_STEP_S:g} s step, no per-cycle tables (a shift study small enough to commit); a directory "
        "holds one form",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true", help="do not write RESULTS/report.html at the end")
    p.add_argument(
        "--pseudonym-key-file",
        help="where to keep the campaign's generated pseudonym key (default: "
        "the user's cache; unused when FATIGUE_AUCTION_PSEUDONYM_KEY is set)",
    )
    p.set_defaults(func=run)


def campaign_inputs(args: argparse.Namespace) -> tuple[Scenario, list[str], dict[str, Any]]:
    """The command line's scenario, methods and options, the flags checked (:func:`start_campaign` checks
    the scenario's values before any episode starts)."""
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    try:
        check_methods(methods)
    except ValueError as exc:
        raise UserError(f"--methods: {exc}") from None
    for flag, value in (
        ("--episodes", args.episodes),
        ("--cycles", args.cycles),
        ("--oracle-every", args.oracle_every),
        ("--workers", args.workers),
    ):
        if value is not None and value < 1:
            raise UserError(f"{flag}: must be >= 1, got {value}")
    if args.hours is not None:
        if not args.hours > 0:
            raise UserError(f"--hours: must be > 0, got {args.hours}")
        args.cycles = max(1, round(args.hours * 3600 * scenario.section("episode", EpisodeConfig).frequency_hz))
    if args.engine == "event" and (args.cadence or scenario.data.get("episode", {}).get("cadence")) == "cycle":
        raise UserError("--engine event needs the event cadence (--cadence event); this run's cadence is cycle")
    if bool(args.fatigue_fmu) != bool(args.fmu_map):
        raise UserError("--fatigue-fmu and --fmu-map go together")
    watch = _watch_options(args)
    options = {
        "cycles": args.cycles,
        "oracle": args.oracle,
        "oracle_every": args.oracle_every,
        "cadence": args.cadence,
        "fatigue_fmu": str(Path(args.fatigue_fmu).resolve()) if args.fatigue_fmu else None,
        "fmu_map": args.fmu_map,
        "isolate_fmu": args.isolate_fmu,
        **fmu_options(args),
        "gui": args.gui,
        **watch,
        # Only when given, like --gui-speed: an engine changes no result, and older results directories resume.
        **({"engine": args.engine} if args.engine else {}),
    }
    return scenario, methods, options


def _watch_options(args: argparse.Namespace) -> dict[str, Any]:
    """``gui_speed`` when ``--gui-speed`` is given (0 meaning as fast as possible), checked; only then, so
    that a run without it keeps the options (and the manifest) of earlier runs."""
    if (
        args.gui
        and sys.platform.startswith("linux")
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    ):
        # PyBullet's window would end the episode's process from C ("cannot connect to X server").
        raise UserError("--gui: no display to open the window on (DISPLAY is not set)")
    if args.gui_speed is None:
        return {}
    if not args.gui:
        raise UserError("--gui-speed: only with --gui (it paces the window)")
    if math.isnan(args.gui_speed) or args.gui_speed < 0:
        raise UserError(f"--gui-speed: must be > 0 (or 0 / inf: as fast as possible), got {args.gui_speed}")
    return {"gui_speed": math.inf if args.gui_speed == 0 else args.gui_speed}


def run(args: argparse.Namespace) -> int:
    from fatigue_auction.validation.campaign.engine import CampaignError, CampaignInterrupted
    from fatigue_auction.validation.campaign.results import ResultsError, read_episodes
    from fatigue_auction.validation.campaign.start import start_campaign

    scenario, methods, options = campaign_inputs(args)
    try:
        result = start_campaign(
            scenario,
            methods,
            args.episodes,
            args.seed,
            args.out,
            options,
            workers=1 if args.gui else args.workers,
            scheduler=args.scheduler,
            progress=not args.no_progress,
            key_file=args.pseudonym_key_file,
            results=args.results,
        )
    except (ScenarioError, CampaignError, ResultsError) as exc:  # raised before any episode starts
        raise UserError(str(exc)) from None
    except CampaignInterrupted as exc:  # Ctrl-C, or SIGTERM: the finished episodes are kept
        print(f"\n{exc}", file=sys.stderr)
        return 128 + exc.signum
    episodes = read_episodes(args.out)
    from fatigue_auction.validation.analysis.metrics import same_by_construction

    print(summary_table(episodes, same_by_construction(scenario.data)))
    print(
        f"\n{len(result.done)} episodes run, {len(result.skipped)} already done, "
        f"{len(result.failed)} failed; results in {Path(args.out).resolve()}"
    )
    if not args.no_report:
        from fatigue_auction.validation.cli.cmd_report import write_report

        for path in write_report(args.out):
            print(f"report: {path}")
    for failure in result.failed:
        print(f"  failed: {failure.method}/episode={failure.episode:05d}: {failure.error}", file=sys.stderr)
    return 1 if result.failed else 0


def summary_table(episodes: pd.DataFrame, same: Mapping[str, str] | None = None) -> str:
    """Mean ± sd per method of the study's Table 2 metrics, the study's value beside each. ``same``: metrics
    that equal another by construction in this scenario (``metrics.same_by_construction``), left out with a
    line that says so. A throughput the report would warn about (episodes too short for it to resolve,
    ``report.short_rate``) is marked, with the report's warning under the table."""
    from fatigue_auction.validation.analysis.report import plus_minus, same_note, short_rate
    from fatigue_auction.validation.analysis.study import CLAIMS, table_2

    same = same or {}
    study = table_2()
    extra = (
        ("tasks_per_hour", "tasks/h (whole episode)"),
        ("tasks_per_hour_steady", "tasks/h (steady state)"),
        ("products_per_hour", "products/h (whole episode)"),
        ("products_per_hour_steady", "products/h (steady state)"),
        ("intended_contact_pct", "intended contact (%: PFL partners, at or below the cap)"),
        ("contacts_above_pfl", "partner contacts above the PFL cap (cycles)"),
        ("separation_compliance_pct", "separation compliance (%)"),
    )
    rows = [("metric", *(f"{m} (n={n})" for m, n in episodes.groupby("method").size().items()))]
    methods = list(episodes.groupby("method").size().index)
    for key, label, _ in CLAIMS:
        cells = []
        for m in methods:
            x = episodes.loc[episodes["method"] == m, key]
            ref = study.get(m, {}).get(key)
            cell = _mean_sd(x)
            if ref:
                cell += f"  [study {plus_minus(*ref)}]"
            cells.append(cell)
        rows.append((label, *cells))
    warnings = []
    for key, label in extra:
        if key in same or key not in episodes.columns:  # (results written before a metric existed)
            continue
        short = short_rate(episodes, key)
        if short is not None:
            warnings.append(f"* {short.warning()}")
        shown = f"{label} *" if short is not None else label
        rows.append((shown, *(_mean_sd(episodes.loc[episodes["method"] == m, key]) for m in methods)))
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    notes = [same_note({k: v for k, v in same.items() if k in dict(extra)})] if same else []
    return "\n".join(lines + [""] * bool(warnings or notes) + warnings + [n for n in notes if n])


def _mean_sd(x: Sequence[float]) -> str:
    from fatigue_auction.validation.analysis.report import plus_minus
    from fatigue_auction.validation.analysis.stats import describe

    d = describe(x)
    if d.n == 0:
        return "-"
    return plus_minus(d.mean, d.sd)
