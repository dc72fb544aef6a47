"""The ``fatigue-auction`` command line: a thin layer over functions a user can import and script.

Each subcommand lives in its own module exposing ``register(subparsers)``; the module sets ``func`` on its
parser, which receives the parsed arguments and returns the process exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from fatigue_auction.validation.cli.errors import UserError

# Modules that contribute subcommands, in the order ``--help`` lists them.
COMMAND_MODULES = [
    "fatigue_auction.validation.cli.cmd_scenario",
    "fatigue_auction.validation.cli.cmd_run",
    "fatigue_auction.validation.cli.cmd_gap",
    "fatigue_auction.validation.cli.cmd_atlas",
    "fatigue_auction.validation.cli.cmd_report",
    "fatigue_auction.validation.cli.cmd_fmu",
    "fatigue_auction.validation.cli.cmd_sensitivity",
    "fatigue_auction.validation.cli.cmd_experiment",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fatigue-auction",
        description="Fatigue-aware combinatorial auctions in a human-robot co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except UserError as exc:
        print(f"fatigue-auction {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
