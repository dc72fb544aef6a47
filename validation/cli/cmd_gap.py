"""``fatigue-auction gap [FILE...] [--generate DIST:GOODSxBIDS ...]``: each allocator's welfare against the
exact optimum, per CATS instance, from files or generated from the five CATS distributions.

Without files or ``--generate`` it solves the example instances shipped in ``allocators/examples`` (the
worst-case witnesses of the greedy, a co-simulation-shaped round with capacities and XOR groups, a CATS
"regions" instance).
"""

from __future__ import annotations

import argparse
import json
import math
from importlib import resources
from pathlib import Path

from fatigue_auction.allocators import ALLOCATORS, WDPInstance, warm_up
from fatigue_auction.allocators.cats import CatsFormatError, read_cats, write_cats
from fatigue_auction.allocators.distributions import parse_spec
from fatigue_auction.allocators.plugged import PluggedAllocatorError, allocators_named
from fatigue_auction.oracle import CvxpyOracle, HighsOracle
from fatigue_auction.oracle.report import GapReport, gap_report
from fatigue_auction.validation.analysis.atlas import generate, instance_label
from fatigue_auction.validation.cli.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gap", help="optimality gap of the allocators on CATS instances (exact HiGHS/cvxpy optimum)")
    p.add_argument("files", nargs="*", metavar="FILE", help="CATS instance files (default: the bundled examples)")
    p.add_argument(
        "--allocators",
        default=",".join(ALLOCATORS),
        help=f"comma-separated, from {', '.join(ALLOCATORS)} (default: all), or a plugged allocator "
        f"(module:function, or an installed entry point's name)",
    )
    p.add_argument(
        "--oracle",
        choices=("highs", "cvxpy"),
        default="highs",
        help="exact solver: highspy directly (fast) or the cvxpy model (reference)",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="S",
        help="seconds per oracle solve; on expiry the best incumbent and dual bound are reported",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument(
        "--generate",
        action="append",
        default=[],
        metavar="DIST:GOODSxBIDS",
        help="solve generated CATS instances (repeatable), e.g. regions:100x1000",
    )
    p.add_argument("--instances", type=int, default=1, metavar="N", help="instances per --generate (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated instances (default 0)")
    p.add_argument("--save", metavar="DIR", help="write each generated instance to DIR as a CATS file")
    p.set_defaults(func=run)


def example_files() -> list[Path]:
    folder = resources.files("fatigue_auction.allocators.examples")
    return sorted(Path(str(f)) for f in folder.iterdir() if f.name.endswith(".txt"))


def run(args: argparse.Namespace) -> int:
    given = [n.strip() for n in args.allocators.split(",") if n.strip()]
    if not given:
        raise UserError(f"--allocators: empty; choose from {', '.join(ALLOCATORS)}")
    try:
        chosen = allocators_named(given, ALLOCATORS)
    except ValueError as exc:
        raise UserError(f"--allocators: {exc}") from None
    names = list(chosen)
    if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise UserError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    oracle = HighsOracle if args.oracle == "highs" else CvxpyOracle
    solve = oracle(time_limit=args.time_limit).solve
    try:
        generated = generated_instances(args.generate, args.instances, args.seed, args.save)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    files = [Path(f) for f in args.files] or ([] if generated else example_files())
    # Untimed first calls: loading compiled kernels and starting HiGHS would otherwise be billed to the
    # first instance.
    warm_up()
    solve(WDPInstance.from_bids(1, [(0, [0], 1.0)]))
    reports = []
    for path in files:
        try:
            inst = read_cats(path)
        except CatsFormatError as exc:
            raise UserError(str(exc)) from None
        label = path.name if not args.files else str(path)
        reports.append(_report(inst, label, chosen, solve))
    for label, inst in generated:
        reports.append(_report(inst, label, chosen, solve))
    if args.json:
        print(json.dumps({"instances": [r.to_dict() for r in reports]}))
    else:
        print(format_table(reports, names))
    return 0


def _report(inst: WDPInstance, label: str, chosen: dict, solve) -> GapReport:
    """The instance's gap report; a plugged allocator that fails on it is refused naming the instance."""
    try:
        return gap_report(inst, label, chosen, solve)
    except PluggedAllocatorError as exc:
        raise UserError(f"{label}: {exc}") from None


def generated_instances(specs: list[str], instances: int, seed: int, save: str | None) -> list[tuple[str, WDPInstance]]:
    """``(label, instance)`` for ``instances`` seeded instances of each ``DIST:GOODSxBIDS``, generated as
    ``fatigue-auction atlas`` does (same seed, same instances); with ``save`` each is written as a CATS file
    and its label is that file's path."""
    if instances < 1:
        raise ValueError(f"--instances must be >= 1, got {instances}")
    out = []
    for spec in specs:
        dist, goods, bids = parse_spec(spec)
        for i in range(instances):
            gen = generate(dist, goods, bids, i, seed)
            label = instance_label(dist, goods, bids, i, seed)
            if save:
                path = Path(save) / f"{label}.cats"
                path.parent.mkdir(parents=True, exist_ok=True)
                write_cats(gen.instance, path, gen.comment(seed=seed) + f"\ninstance {i}")
                label = str(path)
            out.append((label, gen.instance))
    return out


def format_table(reports: list[GapReport], names: list[str]) -> str:
    head = f"{'instance':<28} {'tasks':>5} {'bids':>5} {'optimum':>10} {'status':>10} {'LP bound':>10} {'oracle ms':>9}"
    head += "".join(f" {n + ' ratio':>18}" for n in names)
    lines = [head, "-" * len(head)]
    for r in reports:
        line = (
            f"{r.file[-28:]:<28} {r.tasks:>5} {r.bids:>5} {r.optimum:>10.4g} {r.status:>10} "
            f"{r.lp_bound:>10.4g} {r.oracle_ms:>9.2f}"
        )
        line += "".join(f" {r.allocators[n].ratio:>18.3f}" for n in names)
        lines.append(line)
    lines.append(
        "ratio = allocator welfare / optimum (/ dual bound when status is time_limit). "
        "1 - 1/e = 0.632 is not a guarantee of the paper greedy: its worst case is 1/k."
    )
    return "\n".join(lines)
