"""``fatigue-auction atlas``: the gap atlas over the five CATS distributions (see ``validation.atlas``)."""

from __future__ import annotations

import argparse
import math
import shlex
import sys

from fatigue_auction.allocators import ALLOCATORS
from fatigue_auction.allocators.distributions import DISTRIBUTIONS
from fatigue_auction.allocators.plugged import allocators_named
from fatigue_auction.validation.analysis.atlas import (
    DEFAULT_INSTANCES,
    DEFAULT_SEED,
    DEFAULT_SIZES,
    DEFAULT_TIME_LIMIT_S,
    campaign_source,
    cell_rounds,
    parse_size,
    run_atlas,
)
from fatigue_auction.validation.analysis.atlas_report import write_atlas  # (loaded before a long run, not after it)
from fatigue_auction.validation.cli.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("atlas", help="ratio of every allocator to the proven optimum on the CATS distributions")
    p.add_argument(
        "--sizes",
        default=",".join(f"{g}x{b}" for g, b in DEFAULT_SIZES),
        metavar="GxB,...",
        help="comma-separated goods x bids (default: %(default)s)",
    )
    p.add_argument(
        "--distributions",
        default=",".join(DISTRIBUTIONS),
        metavar="D,...",
        help=f"comma-separated, from {', '.join(DISTRIBUTIONS)} (default: all)",
    )
    p.add_argument(
        "--instances",
        type=int,
        default=DEFAULT_INSTANCES,
        metavar="N",
        help="seeded instances per distribution and size (default: %(default)s)",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="S",
        help="HiGHS seconds per instance; beyond it the ratio is against the proven bound (default: %(default)s)",
    )
    p.add_argument(
        "--allocators",
        default=",".join(ALLOCATORS),
        metavar="A,...",
        help="comma-separated, built-in (default: %(default)s) or plugged (module:function, or an installed "
        "entry point's name)",
    )
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="atlas seed (default: %(default)s)")
    p.add_argument("--cell", metavar="DIR", help="a campaign's results folder: its checked rounds on the same axes")
    p.add_argument(
        "--out",
        default="gap-atlas",
        metavar="DIR",
        help="folder for gap-atlas.md, gap-atlas.parquet and gap-atlas_files/ (default: %(default)s)",
    )
    p.add_argument("--quiet", action="store_true", help="no line per instance on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        sizes = [parse_size(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError as exc:
        raise UserError(f"--sizes: {exc}") from None
    dists = [d.strip() for d in args.distributions.split(",") if d.strip()]
    unknown = [d for d in dists if d not in DISTRIBUTIONS]
    if unknown or not dists or not sizes:
        raise UserError(
            f"--distributions: unknown {', '.join(unknown) or '(empty)'}; choose from {', '.join(DISTRIBUTIONS)}"
            if unknown or not dists
            else "--sizes: empty"
        )
    if "matching" in dists and any(g % 4 for g, _ in sizes):
        raise UserError("--sizes: matching needs goods divisible by the 4 airports")
    if args.instances < 1:
        raise UserError(f"--instances must be >= 1, got {args.instances}")
    if not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise UserError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    names = [a.strip() for a in args.allocators.split(",") if a.strip()]
    try:  # imported and checked now, not after the first instance's solve
        allocators_named(names, ALLOCATORS)
    except ValueError as exc:
        raise UserError(f"--allocators: {exc}") from None
    if not names:
        raise UserError("--allocators: empty")
    cell, source = None, ""
    if args.cell:
        cell = cell_rounds(args.cell)
        source = campaign_source(args.cell)
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    atlas = run_atlas(sizes, dists, args.instances, args.time_limit, args.seed, names, progress)
    # Every option spelled out, so that the report names a command that reproduces it whatever the defaults.
    command = " ".join(
        shlex.quote(a)
        for a in [
            "fatigue-auction",
            "atlas",
            "--sizes",
            args.sizes,
            "--distributions",
            args.distributions,
            "--instances",
            str(args.instances),
            "--time-limit",
            f"{args.time_limit:g}",
            "--seed",
            str(args.seed),
            *(["--allocators", args.allocators] if names != list(ALLOCATORS) else []),
            *(["--cell", args.cell] if args.cell else []),
            "--out",
            args.out,
        ]
    )
    report = write_atlas(atlas, args.out, command, cell, source)
    print(f"{len(atlas.rows)} instances in {atlas.seconds:.0f} s; report {report}")
    return 0
