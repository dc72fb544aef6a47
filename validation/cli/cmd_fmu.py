"""``fatigue-auction fmu build|check``: build the project's fatigue FMUs; try any FMU before a campaign."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from fatigue_auction.validation.cli.errors import UserError

CHECK_LOAD = 0.3
CHECK_SECONDS = 60.0
CHECK_STEP = 0.1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fmu", help="build the fatigue FMUs, or check a fatigue FMU (ours or a third party's)")
    fmu_sub = p.add_subparsers(dest="fmu_command", metavar="ACTION", required=True)

    b = fmu_sub.add_parser("build", help="build linear, 3ccr and ma as FMUs (binaries + sources)")
    b.add_argument("--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build")
    b.add_argument("--out", default="out/fmus", help="output folder (default: out/fmus)")
    b.set_defaults(func=run_build)

    c = fmu_sub.add_parser(
        "check",
        help="validate an FMU, its variable map, and simulate 60 s at TL = 0.3",
        description="Checks an FMU as a campaign would: blocking findings stop it, advisory "
        "ones (a deviation from the standard this use does not depend on) are printed as "
        "warnings with the clause of the standard; --strict refuses those too.",
    )
    c.add_argument("path", help="the .fmu file, or a project model name (linear, 3ccr, ma)")
    add_fmu_map_option(c)
    add_fmu_options(c, param_flags=("--fmu-param", "--param"))
    c.add_argument("--isolate-fmu", action="store_true", help="run the FMU in a child process")
    c.set_defaults(func=run_check)


def add_fmu_map_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--fmu-map",
        metavar="load=NAME,fatigue=NAME[,rest=NAME]",
        help="which FMU variables are the load input, the fatigue output and the rest flag",
    )


def add_fmu_options(parser: argparse.ArgumentParser, param_flags: tuple[str, ...] = ("--fmu-param",)) -> None:
    """The options ``run`` and ``fmu check`` share: parameters, the interface, strictness."""
    parser.add_argument(
        *param_flags,
        dest="fmu_param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set an FMU parameter before initialisation (repeatable; over the scenario's [fatigue.parameters])",
    )
    parser.add_argument(
        "--fmi-interface",
        choices=("cs", "me"),
        help="Co-Simulation or Model Exchange, for an FMU that has both (default: cs)",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="refuse an FMU with advisory findings too (deviations from the standard that this use does not depend on)",
    )


def fmu_options(args: argparse.Namespace) -> dict[str, Any]:
    """The shared options as the fields of ``EpisodeOptions`` (``fmu_params``, ``fmi_interface``, ``strict_fmu``)."""
    from fatigue_auction.fmus.parameters import parse_parameter

    try:
        params = dict(parse_parameter(p) for p in args.fmu_param)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    return {"fmu_params": params or None, "fmi_interface": args.fmi_interface, "strict_fmu": args.strict}


def run_build(args: argparse.Namespace) -> int:
    from fatigue_auction.fmus.build import FMUBuildError, build_all

    versions = (2, 3) if args.fmi == "both" else (int(args.fmi),)
    try:
        for path in build_all(args.out, fmi=versions):
            print(path)
    except FMUBuildError as exc:
        raise UserError(str(exc)) from None
    return 0


def run_check(args: argparse.Namespace) -> int:
    from fatigue_auction.fmus.build import MODELS, FMUBuildError, fmu_path
    from fatigue_auction.fmus.checks import FMUCheckError, parse_fmu_map
    from fatigue_auction.fmus.findings import rule
    from fatigue_auction.fmus.interface import FatigueFMUError
    from fatigue_auction.fmus.runtime import open_fatigue_unit

    options = fmu_options(args)
    params = options["fmu_params"] or {}
    if args.path in MODELS and MODELS[args.path].overridden(params):
        raise UserError(f"--param: {MODELS[args.path].overridden(params)}")
    stage = "instantiation"  # what a FatigueFMUError is, unless it says itself: set-up, then the trial
    try:
        path = fmu_path(args.path) if args.path in MODELS else Path(args.path)
        vmap = parse_fmu_map(args.fmu_map) if args.fmu_map else None
        with open_fatigue_unit(
            path,
            vmap,
            params,
            "check",
            isolate=args.isolate_fmu,
            interface=options["fmi_interface"],
            strict=options["strict_fmu"],
        ) as unit:
            stage = "trial-output"
            _print_description(unit, path)
            unit.set_load(CHECK_LOAD)
            for _ in range(round(CHECK_SECONDS / CHECK_STEP)):
                unit.step(CHECK_STEP)
            print(f"\nafter {CHECK_SECONDS:g} s at {unit.variable_map.load} = {CHECK_LOAD}:")
            for name, value in unit.outputs().items():
                print(f"  {name:28s} {value:.6g}")
            advisories = unit.advisories
    except FatigueFMUError as exc:
        found = rule(exc.code or stage)
        raise UserError(f"{exc}\n  - {found.severity} [{found.code}; {found.clause}]: {found.why}") from None
    except (FMUCheckError, FMUBuildError, ValueError) as exc:
        raise UserError(str(exc)) from None
    for finding in advisories:
        print(f"warning: advisory: {finding}", file=sys.stderr)
    verdict = f"OK with {len(advisories)} advisory warning(s) (--strict refuses them)" if advisories else "OK"
    print(f"\n{path}: {verdict}")
    return 0


def _print_description(unit: Any, path: Path) -> None:
    from fmpy import read_model_description

    from fatigue_auction.fmus.checks import INTERFACE_NAMES, interface_element

    md = read_model_description(str(path))
    kind = interface_element(md, unit.interface)
    print(
        f"{path}: FMI {md.fmiVersion} {INTERFACE_NAMES[unit.interface]}, model {md.modelName!r}, "
        f"generated by {md.generationTool or 'unknown tool'}"
    )
    print(
        f"  variable map: load={unit.variable_map.load}, fatigue={unit.variable_map.fatigue}, "
        f"rest={unit.variable_map.rest or '-'}"
    )
    step = (
        f"canHandleVariableCommunicationStepSize={kind.canHandleVariableCommunicationStepSize}, "
        if unit.interface == "cs"
        else f"{md.numberOfContinuousStates} continuous state(s), integrated by {unit.solver}, "
    )
    print(
        f"  {step}canGetAndSetFMUstate={kind.canGetAndSetFMUstate}"
        + ("" if kind.canGetAndSetFMUstate else " (predictions will extrapolate)")
    )
    print("  variables:")
    for v in md.modelVariables:
        start = "" if v.start is None else f" start={v.start}"
        print(f"    {v.name:28s} {v.causality:20s} {v.type:12s}{start}")
