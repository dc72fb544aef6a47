"""``fatigue-auction sensitivity``: re-run the co-simulation per setting of one parameter, then the report."""

from __future__ import annotations

import argparse
import sys

from fatigue_auction.validation.campaign.sensitivity import DEFAULT_METHODS, DEFAULT_RUNS, FREQUENCIES_HZ
from fatigue_auction.validation.campaign.sensitivity_plan import PARAMS
from fatigue_auction.validation.cli.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sensitivity",
        help="re-run the co-simulation with one parameter changed (sensitivity analysis)",
        description="Re-runs the real co-simulation for every setting of one parameter (a campaign per setting "
        "in OUT/<param>=<value>/, same episode seeds for every setting) and writes "
        "OUT/sensitivity.parquet and OUT/sensitivity.html. The defaults (5 runs, the scenario's "
        "2500 cycles, baseline and paper, 3 settings: 30 episodes) take a few minutes on 2 cores; "
        "the study used 100 runs per setting (--runs 100).",
    )
    p.add_argument("scenario", nargs="?", help="scenario TOML laid over the study's defaults")
    p.add_argument(
        "--param",
        required=True,
        choices=list(PARAMS),
        help="fatigue_rate (multiplier of the fatigue FMUs' fatigue rate), w1..w4 (auction weights), frequency (Hz)",
    )
    p.add_argument(
        "--values",
        help="comma-separated settings (default: nominal and +-10 %% for the rates and "
        f"weights, {'/'.join(f'{f:g}' for f in FREQUENCIES_HZ)} Hz for frequency)",
    )
    p.add_argument(
        "--runs",
        type=int,
        default=DEFAULT_RUNS,
        help=f"Monte Carlo episodes per setting and method (default {DEFAULT_RUNS}; the study: 100)",
    )
    p.add_argument(
        "--cycles",
        type=int,
        help="cycles per episode at the nominal frequency (default: the "
        "scenario's episode.cycles; frequency settings scale them)",
    )
    p.add_argument("--methods", default=",".join(DEFAULT_METHODS), help="comma-separated methods")
    p.add_argument("--out", help="output directory (default: sensitivity-<param>; a rerun resumes it)")
    p.add_argument("--workers", type=int, help="parallel episode processes (default: the machine's cores)")
    p.add_argument(
        "--oracle",
        choices=("highs", "off"),
        default="highs",
        help="check every auction round against the exact optimum (default highs)",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the episode seeds (shared by every setting)")
    p.add_argument("--markdown", action="store_true", help="also write OUT/sensitivity.md")
    p.add_argument("--no-progress", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fatigue_auction.twin.scenario import ScenarioError, load_scenario
    from fatigue_auction.validation.analysis.sensitivity import write_sensitivity_report
    from fatigue_auction.validation.campaign.engine import CampaignInterrupted
    from fatigue_auction.validation.campaign.sensitivity import parse_values, run_sensitivity
    from fatigue_auction.validation.campaign.sensitivity_plan import SensitivityError

    try:
        scenario = load_scenario(args.scenario)
        values = parse_values(args.values) if args.values is not None else None
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        result = run_sensitivity(
            scenario,
            args.param,
            values,
            runs=args.runs,
            cycles=args.cycles,
            methods=methods,
            out=args.out,
            workers=args.workers,
            oracle=args.oracle,
            seed=args.seed,
            progress=not args.no_progress,
        )
    except (ScenarioError, SensitivityError) as exc:
        raise UserError(str(exc)) from None
    except CampaignInterrupted as exc:
        print(f"\n{exc}; run the same command again to finish", file=sys.stderr)
        return 130
    for path in write_sensitivity_report(result.out, markdown=args.markdown):
        print(f"report: {path}")
    print(f"{len(result.settings)} settings in {result.out.resolve()}; {result.failed} episodes failed")
    return 1 if result.failed else 0
