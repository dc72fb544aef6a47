"""``fatigue-auction report RESULTS_DIR [--out FILE.html] [--markdown FILE.md]``: the campaign report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from fatigue_auction.validation.cli.errors import UserError

if TYPE_CHECKING:  # for an annotation only
    import numpy as np

DEFAULT_HTML = "report.html"  # inside the results directory


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="write the HTML (and Markdown) report of a results directory")
    p.add_argument(
        "results_dir",
        metavar="RESULTS_DIR",
        help="a directory written by 'fatigue-auction run' (or by 'experiment': its comparison report)",
    )
    p.add_argument("--out", metavar="FILE.html", help=f"HTML report (default: RESULTS_DIR/{DEFAULT_HTML})")
    p.add_argument("--markdown", metavar="FILE.md", help="also write a Markdown twin (figures beside it)")
    p.add_argument("--no-snapshots", action="store_true", help="leave out the rendered pictures of the cell")
    p.set_defaults(func=run)


def write_report(
    results_dir: str | Path, html: str | Path | None = None, markdown: str | Path | None = None, snapshots: bool = True
) -> list[Path]:
    """Build the report of ``results_dir`` (with one rendered picture of the cell per human role, from the
    scenario in its manifest) and write it; returns the files written."""
    from fatigue_auction.validation.analysis.report import build_report, write_html, write_markdown
    from fatigue_auction.validation.campaign.results import read_manifest

    results = Path(results_dir)
    cell = None
    render = None
    if snapshots:
        from fatigue_auction.twin.cell import Cell
        from fatigue_auction.twin.scenario import Scenario, ScenarioError
        from fatigue_auction.twin.semaphore import COLOURS

        try:
            cell = Cell(Scenario(read_manifest(results)["scenario"], f"{results}/manifest.json"))
        except (ScenarioError, KeyError) as exc:
            # Results written by other tools may carry no complete scenario: the report goes without pictures.
            print(f"no cell snapshots: {exc}", file=sys.stderr)
        else:

            def render(role: str, colour: int, w: int, h: int) -> np.ndarray:
                return cell.render(role, COLOURS[colour], w, h, human=0)

    try:
        report = build_report(results, render=render)
    finally:
        if cell is not None:
            cell.close()
    written = [write_html(report, Path(html) if html else results / DEFAULT_HTML)]
    if markdown:
        written.append(write_markdown(report, markdown))
    return written


def run(args: argparse.Namespace) -> int:
    from fatigue_auction.validation.campaign.experiment import PLAN_FILE
    from fatigue_auction.validation.campaign.results import ResultsError

    results = Path(args.results_dir)
    if (results / PLAN_FILE).is_file() and not (results / "manifest.json").exists():
        if args.out or args.markdown:
            raise UserError(
                f"{results}: an experiment's report is always {results}/report.html and report.md "
                f"(--out and --markdown are for a campaign's)"
            )
        from fatigue_auction.validation.analysis.experiment_report import write_experiment_report

        for path in write_experiment_report(results):
            print(f"report: {path}")
        return 0
    try:
        written = write_report(args.results_dir, args.out, args.markdown, snapshots=not args.no_snapshots)
    except ResultsError as exc:
        raise UserError(str(exc)) from None
    for path in written:
        print(f"report: {path}")
    return 0
