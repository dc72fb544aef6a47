"""``fatigue-auction experiment FILE.toml``: a factorial design, one campaign per cell, one report comparing them."""

from __future__ import annotations

import argparse
import sys

from fatigue_auction.validation.cli.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run a factorial design from a TOML file (a campaign per cell) and compare the cells",
        description='Runs the design in FILE.toml (README "Experiments"): one campaign per cell of the cross '
        "product of its factors' levels, in OUT/cells/<cell>/ (each resumable like 'run'), then "
        "writes OUT/experiment.parquet, OUT/report.html and OUT/report.md. A rerun resumes: finished "
        "cells and episodes are skipped. Everything is checked before any episode runs.",
    )
    p.add_argument("design", metavar="FILE.toml", help="the design file (e.g. experiments/example.toml)")
    p.add_argument("--out", help="output directory (default: the design's experiment.out)")
    p.add_argument("--episodes", type=int, help="episodes per cell and method (default: the design's)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--cycles", type=int, help="cycles per episode, for every cell (replaces the design's)")
    length.add_argument("--hours", type=float, help="simulated hours per episode, for every cell")
    p.add_argument("--seed", type=int, help="campaign seed of every cell (default: the design's)")
    p.add_argument("--workers", type=int, help="parallel episode processes (default: the machine's cores)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port) to run the cells on a cluster")
    p.add_argument("--dry-run", action="store_true", help="check the design and list its cells; run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fatigue_auction.validation.analysis.experiment_report import write_experiment_report
    from fatigue_auction.validation.campaign.engine import CampaignInterrupted
    from fatigue_auction.validation.campaign.experiment import (
        ExperimentError,
        cell_dir,
        check_design,
        load_design,
        run_experiment,
    )

    try:
        design = load_design(
            args.design, episodes=args.episodes, cycles=args.cycles, hours=args.hours, seed=args.seed, out=args.out
        )
        if args.dry_run:
            check_design(design)
            print(f"{design.name}: {len(design.cells)} cells x {design.episodes} episodes per method, in {design.out}")
            for cell in design.cells:
                print(f"  {cell_dir(design.out, cell)}  methods {', '.join(cell.run['methods'])}")
            return 0
        result = run_experiment(design, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    except ExperimentError as exc:
        raise UserError(str(exc)) from None
    except CampaignInterrupted as exc:
        print(f"\n{exc}; run the same command again to finish", file=sys.stderr)
        return 130
    for path in write_experiment_report(result.out):
        print(f"report: {path}")
    print(
        f"{len(design.cells)} cells in {result.out.resolve()}: {result.done} episodes run, {result.skipped} "
        f"already done, {result.failed} failed"
    )
    for name, campaign in result.campaigns.items():
        for failure in campaign.failed:
            print(f"  failed: {name}/{failure.method}/episode={failure.episode:05d}: {failure.error}", file=sys.stderr)
    return 1 if result.failed else 0
