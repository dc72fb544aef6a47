"""Experiments as data: a factorial design over a scenario, one campaign per cell, in a TOML file.

A design file (README "Experiments")::

    [experiment]
    name = "takt-and-bundles"     # default: the file's stem
    scenario = "paper"            # a bundled name, or a path relative to the design file (default: paper)
    episodes = 5                  # episodes per cell and method
    seed = 1                      # campaign seed of every cell (default 1): common random numbers across cells
    out = "results/takt-and-bundles"   # relative to the current directory (default: results-<name>)

    [options]                     # run options fixed for every cell (those of `fatigue-auction run`)
    methods = ["baseline", "paper"]
    cycles = 2500                 # or hours = 8
    oracle = "highs"              # highs | cvxpy | off
    # oracle_every = 1, cadence = "cycle" | "event", engine = "step" | "event"
    # results = "full" | "compact"   # the results form (campaign/compact.py); not a factor

    [factors]                     # one axis per key; the cells are the cross product of the levels
    "workflow.takt_s" = [30.0, 20.0]     # a scenario key (dotted), as `Scenario.with_overrides` takes it
    "bids.bundle_size" = [1, 2]
    # a run option too: oracle = ["highs", "off"], methods = [["baseline"], ["paper", "los"]], cycles = [...]

A factor is a dotted scenario key (``section.key``; unquoted TOML dotted keys and sub-tables are the same
thing) or a run option (:data:`OPTIONS`, never dotted). Every cell is an ordinary campaign, run by
:func:`~fatigue_auction.validation.campaign.start.start_campaign` into ``OUT/cells/<cell name>/`` (the
results layout of ``fatigue-auction run``: resumable, with its manifest; ``fatigue-auction report`` reads it).
With the run options a design gives, a cell's manifest is the one ``fatigue-auction run`` writes for the same
flags, so a cell and a ``run`` campaign resume each other. ``OUT/experiment.json`` records the design and its
cells; :mod:`fatigue_auction.validation.analysis.experiment_report` compares the cells.

Cell names (:func:`cell_name`) are ``key=level`` joined by ``,`` with the factors' keys sorted (so reordering
the file renames nothing), numbers with 12 significant digits, method lists joined by ``+``; a level that is not
filesystem-safe as written, or a name longer than :data:`MAX_NAME`, gets a hash of the cell's levels.
A design with no factors has one cell, ``default``.

Every input is checked before any episode runs, with the file and the key named (:class:`ExperimentError`):
unknown sections, keys and options, a scenario key the scenario does not have (its own validation), an empty
level list, a factor given twice (or both fixed and varied), an unknown method, impossible values of any cell
(the campaign's own checks), and a cell whose results on disk were run with another configuration.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fatigue_auction.twin.scenario import Scenario, ScenarioError, load_scenario
from fatigue_auction.validation.campaign.compact import FORMS, FULL
from fatigue_auction.validation.campaign.sensitivity_plan import value_label

# The run options a design may fix or vary, with what each takes (the flags of `fatigue-auction run`).
OPTIONS = {
    "methods": "a list of methods",
    "cycles": "an integer >= 1 (cycles per episode)",
    "hours": "a number > 0 (simulated hours per episode)",
    "oracle": "highs, cvxpy or off",
    "oracle_every": "an integer >= 1 (check every n-th auction round)",
    "cadence": "cycle or event",
    "engine": "step or event",
    "results": "full or compact (the results form, campaign/compact.py; fixed for the whole design)",
}
EXPERIMENT_KEYS = ("name", "scenario", "episodes", "seed", "out")
SECTIONS = ("experiment", "options", "factors")
DEFAULT_SEED = 1
DEFAULT_METHODS = ("baseline", "paper")
CELLS = "cells"
PLAN_FILE = "experiment.json"
DEFAULT_CELL = "default"
MAX_NAME = 80  # longer cell names keep a readable prefix and a hash
HASH_CHARS = 8
_SAFE = re.compile(r"^[A-Za-z0-9._+\-]*$")  # a level's label as it may stand in a directory name


class ExperimentError(ValueError):
    """A design that cannot run as written; the message names the file and the key."""


@dataclass(frozen=True)
class Factor:
    """One axis of the design: a dotted scenario key or a run option, and its levels in the file's order."""

    key: str
    levels: tuple[Any, ...]

    @property
    def is_option(self) -> bool:
        return self.key in OPTIONS


@dataclass(frozen=True)
class Cell:
    """One cell of the design: a level of every factor, its campaign's scenario overrides and run options."""

    name: str
    levels: Mapping[str, Any]  # factor key -> level, in the design's factor order
    overrides: Mapping[str, Any]  # dotted scenario key -> value
    run: Mapping[str, Any]  # run options: methods, cycles or hours, oracle, ...


@dataclass
class Design:
    """A parsed, checked design file (:func:`load_design`)."""

    path: Path
    name: str
    scenario: Scenario
    scenario_ref: str  # as the file names it
    episodes: int
    seed: int
    out: Path
    options: dict[str, Any]  # fixed run options
    factors: list[Factor]
    cells: list[Cell] = field(default_factory=list)

    def cell(self, name: str) -> Cell:
        return next(c for c in self.cells if c.name == name)


@dataclass
class ExperimentResult:
    design: Design
    out: Path
    campaigns: dict[str, Any] = field(default_factory=dict)  # cell name -> CampaignResult

    @property
    def done(self) -> int:
        return sum(len(c.done) for c in self.campaigns.values())

    @property
    def skipped(self) -> int:
        return sum(len(c.skipped) for c in self.campaigns.values())

    @property
    def failed(self) -> int:
        return sum(len(c.failed) for c in self.campaigns.values())


# ------------------------------------------------------------------------------------------ names


def level_label(level: Any) -> str:
    """A level as a cell name writes it: numbers with 12 significant digits, booleans as true/false, lists
    joined by ``+`` (a method list: ``baseline+paper``), strings as they are."""
    if isinstance(level, bool):
        return "true" if level else "false"
    if isinstance(level, int):
        return str(level)
    if isinstance(level, float):
        return value_label(level)
    if isinstance(level, (list, tuple)):
        return "+".join(level_label(x) for x in level)
    if isinstance(level, Mapping):
        return "+".join(f"{k}-{level_label(v)}" for k, v in level.items())
    return str(level)


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def cell_name(levels: Mapping[str, Any]) -> str:
    """The directory name of the cell with these factor levels (see the module docstring)."""
    if not levels:
        return DEFAULT_CELL
    parts, exact = [], True
    for key in sorted(levels):
        label = level_label(levels[key])
        if not label or not _SAFE.match(label) or label in (".", ".."):
            exact = False
            label = re.sub(r"[^A-Za-z0-9._+\-]+", "-", label).strip("-.") or "x"
        parts.append(f"{key}={label}")
    name = ",".join(parts)
    if exact and len(name) <= MAX_NAME:
        return name
    digest = hashlib.sha256(_canonical({k: levels[k] for k in sorted(levels)}).encode()).hexdigest()[:HASH_CHARS]
    return f"{name[: MAX_NAME - HASH_CHARS - 1].rstrip(',=')}-{digest}"


def cross_product(factors: Sequence[Factor]) -> list[dict[str, Any]]:
    """Every combination of the factors' levels, the first factor varying slowest (one empty combination for
    no factors)."""
    return [
        dict(zip((f.key for f in factors), combo, strict=True))
        for combo in itertools.product(*(f.levels for f in factors))
    ]


def plan_cells(factors: Sequence[Factor], options: Mapping[str, Any]) -> list[Cell]:
    """The design's cells: the cross product, each with its scenario overrides and its run options (the
    fixed ``options`` with the option factors' levels laid over them)."""
    cells = []
    for levels in cross_product(factors):
        overrides = {k: v for k, v in levels.items() if k not in OPTIONS}
        run = {**options, **{k: v for k, v in levels.items() if k in OPTIONS}}
        cells.append(Cell(cell_name(levels), levels, overrides, run))
    names = [c.name for c in cells]
    if len(set(names)) != len(names):  # (the hash makes this a collision of sha256 prefixes)
        raise ExperimentError(f"two cells share the name {next(n for n in names if names.count(n) > 1)!r}")
    return cells


# ------------------------------------------------------------------------------------------ the file


def load_design(
    path: str | Path,
    *,
    episodes: int | None = None,
    cycles: int | None = None,
    hours: float | None = None,
    seed: int | None = None,
    out: str | Path | None = None,
) -> Design:
    """Read and check the design file at ``path``; the keyword arguments override the file's (the command
    line's ``--episodes`` ...; ``cycles`` or ``hours`` replaces the fixed length, and is refused when the
    length is a factor). Raises :class:`ExperimentError` naming the file and the key."""
    path = Path(path)
    where = str(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ExperimentError(f"{where}: design file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"{where}: not valid TOML: {exc}") from None
    for section in data:
        if section not in SECTIONS:
            raise ExperimentError(f"{where}: unknown section [{section}] (known: {', '.join(SECTIONS)})")
        if not isinstance(data[section], Mapping):
            raise ExperimentError(f"{where}: [{section}] must be a table")
    head = data.get("experiment", {})
    for key in head:
        if key not in EXPERIMENT_KEYS:
            raise ExperimentError(f"{where}: unknown key 'experiment.{key}' (known: {', '.join(EXPERIMENT_KEYS)})")
    name = _string(head.get("name", path.stem), where, "experiment.name")
    ref = _string(head.get("scenario", "paper"), where, "experiment.scenario")
    scenario = _load_scenario(ref, path, where)
    if "episodes" not in head and episodes is None:
        raise ExperimentError(f"{where}: 'experiment.episodes' is missing (episodes per cell and method)")
    n = episodes if episodes is not None else head["episodes"]
    _integer(n, where, "experiment.episodes" if episodes is None else "--episodes", minimum=1)
    s = seed if seed is not None else head.get("seed", DEFAULT_SEED)
    _integer(s, where, "experiment.seed" if seed is None else "--seed", minimum=0)
    target = (
        Path(out) if out is not None else Path(_string(head.get("out", f"results-{name}"), where, "experiment.out"))
    )

    options = {}
    for key, value in data.get("options", {}).items():
        options[key] = _option(key, value, where, f"options.{key}")
    if "cycles" in options and "hours" in options:
        raise ExperimentError(f"{where}: 'options.cycles' and 'options.hours' are both given (give one length)")
    factors = _factors(data.get("factors", {}), where)
    keys = [f.key for f in factors]
    if "results" in keys:
        raise ExperimentError(
            f"{where}: 'factors.results': the results form is one for the whole design; give it in [options]"
        )
    for key in keys:
        if key in options:
            raise ExperimentError(f"{where}: '{key}' is given twice: fixed in [options] and a factor in [factors]")
    length = [k for k in ("cycles", "hours") if k in keys]
    if len(length) == 2 or (length and ("cycles" in options or "hours" in options)):
        raise ExperimentError(f"{where}: the episode length is given twice ('cycles' and 'hours'; give one)")
    if cycles is not None or hours is not None:
        flag = "--cycles" if cycles is not None else "--hours"
        if length:
            raise ExperimentError(f"{where}: {flag}: the episode length is a factor here ('factors.{length[0]}')")
        options.pop("cycles", None)
        options.pop("hours", None)
        if cycles is not None:
            options["cycles"] = _option("cycles", cycles, where, "--cycles")
        else:
            options["hours"] = _option("hours", hours, where, "--hours")
    if "methods" not in options and "methods" not in keys:
        options["methods"] = list(DEFAULT_METHODS)
    for factor in factors:  # each level of a scenario factor is a valid value of its key
        if not factor.is_option:
            for i, level in enumerate(factor.levels):
                try:
                    scenario.with_overrides({factor.key: level}, label=f"{where}: [factors]")
                except ScenarioError as exc:
                    raise ExperimentError(f"{exc} (level {i + 1} of '{factor.key}')") from None
    design = Design(path, name, scenario, ref, int(n), int(s), target, options, factors)
    design.cells = plan_cells(factors, options)
    return design


def _load_scenario(ref: str, design_path: Path, where: str) -> Scenario:
    bundled = Path(ref).name == ref and not ref.endswith(".toml")
    try:
        return load_scenario(ref if bundled else design_path.parent / ref)
    except ScenarioError as exc:
        raise ExperimentError(f"{where}: experiment.scenario: {exc}") from None


def _string(value: Any, where: str, key: str) -> str:
    if not isinstance(value, str) or not value:
        raise ExperimentError(f"{where}: '{key}' must be a non-empty string, got {value!r}")
    return value


def _integer(value: Any, where: str, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ExperimentError(f"{where}: '{key}' must be an integer >= {minimum}, got {value!r}")
    return value


def _option(key: str, value: Any, where: str, label: str) -> Any:
    """A run option's value, checked; ``label`` names it in the message."""
    from fatigue_auction.twin.methods import check_methods

    if key not in OPTIONS:
        raise ExperimentError(
            f"{where}: unknown option '{label}' (options: {', '.join(OPTIONS)}; a scenario "
            f"key is dotted, e.g. 'workflow.takt_s')"
        )
    bad = ExperimentError(f"{where}: '{label}' must be {OPTIONS[key]}, got {value!r}")
    if key == "methods":
        methods = [value] if isinstance(value, str) else value
        if not isinstance(methods, list) or not methods or not all(isinstance(m, str) for m in methods):
            raise bad
        try:
            check_methods(methods)
        except ValueError as exc:
            raise ExperimentError(f"{where}: '{label}': {exc}") from None
        if len(set(methods)) != len(methods):
            raise ExperimentError(f"{where}: '{label}': a method is listed twice ({', '.join(methods)})")
        return list(methods)
    if key in ("cycles", "oracle_every"):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise bad
        return value
    if key == "hours":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0 and math.isfinite(value)):
            raise bad
        return float(value)
    choices = {
        "oracle": ("highs", "cvxpy", "off"),
        "cadence": ("cycle", "event"),
        "engine": ("step", "event"),
        "results": FORMS,
    }[key]
    if value not in choices:
        raise bad
    return value


def _flatten(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``{"workflow": {"takt_s": [..]}}`` and ``{"workflow.takt_s": [..]}`` both as ``("workflow.takt_s", [..])``."""
    items = []
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            items.extend(_flatten(value, f"{dotted}."))
        else:
            items.append((dotted, value))
    return items


def _factors(table: Mapping[str, Any], where: str) -> list[Factor]:
    factors: list[Factor] = []
    seen: set[str] = set()
    for key, given in _flatten(table):
        label = f"factors.{key}"
        if key in seen:
            raise ExperimentError(f"{where}: factor '{key}' is given twice in [factors]")
        seen.add(key)
        if "." not in key and key not in OPTIONS:
            _option(key, None, where, label)  # raises: unknown option
        if not isinstance(given, list):
            raise ExperimentError(f"{where}: '{label}' must be a list of levels, e.g. [1, 2], got {given!r}")
        if not given:
            raise ExperimentError(f"{where}: '{label}' has no levels (give at least one)")
        levels = given
        if key in OPTIONS:
            levels = [_option(key, level, where, f"{label}[{i}]") for i, level in enumerate(given)]
        labels = [_canonical(level) for level in levels]
        for i, text in enumerate(labels):
            if labels.index(text) != i or level_label(levels[i]) in map(level_label, levels[:i]):
                raise ExperimentError(f"{where}: '{label}': level {level_label(levels[i])!r} is listed twice")
        factors.append(Factor(key, tuple(levels)))
    return factors


# ------------------------------------------------------------------------------------------ a cell's campaign


def cell_scenario(design: Design, cell: Cell) -> Scenario:
    """The cell's scenario: the design's with the cell's scenario levels laid over it."""
    return design.scenario.with_overrides(dict(cell.overrides), label=cell.name)


def ran_scenario(out: str | Path, cell: Mapping[str, Any]) -> Scenario:
    """The scenario a cell's campaign ran (``cell`` a cell of ``experiment.json``): :func:`cell_scenario`'s
    result as the cell's manifest records it. The report reads it from there rather than rebuilding it from
    the design file, which may have changed since (:func:`check_design` keeps the two equal for a rerun)."""
    from fatigue_auction.validation.campaign.results import read_manifest

    folder = Path(out) / cell["dir"]
    data = dict(read_manifest(folder)["scenario"])
    for name, section in load_scenario().data.items():  # a section added since the run: its default then
        data.setdefault(name, section)
    return Scenario(data, f"{folder}/manifest.json")


def cell_options(design: Design, cell: Cell, scenario: Scenario | None = None) -> dict[str, Any]:
    """The cell campaign's options, as :func:`start_campaign` takes them: the same dict ``fatigue-auction
    run`` builds for the same flags (so the manifests agree), ``hours`` turned into cycles at the cell's
    frequency."""
    from fatigue_auction.twin.episode_config import EpisodeConfig

    run = cell.run
    cycles = run.get("cycles")
    if "hours" in run:
        scenario = scenario or cell_scenario(design, cell)
        cycles = max(1, round(run["hours"] * 3600 * scenario.section("episode", EpisodeConfig).frequency_hz))
    return {
        "cycles": cycles,
        "oracle": run.get("oracle", "highs"),
        "oracle_every": run.get("oracle_every"),
        "cadence": run.get("cadence"),
        "fatigue_fmu": None,
        "fmu_map": None,
        "isolate_fmu": False,
        "fmu_params": None,
        "fmi_interface": None,
        "strict_fmu": False,
        "gui": False,
        **({"engine": run["engine"]} if run.get("engine") else {}),
    }


def cell_dir(out: str | Path, cell: Cell) -> Path:
    return Path(out) / CELLS / cell.name


def check_design(design: Design, out: Path | None = None) -> None:
    """Check every cell as its campaign would (the scenario's values, the options), and that the results a
    cell already has in ``out`` were run with the configuration the design now gives it; raises
    :class:`ExperimentError` naming the file, the cell and the key."""
    from fatigue_auction.twin.methods import plugged_methods
    from fatigue_auction.validation.campaign.engine import episode_seed
    from fatigue_auction.validation.campaign.results import MANIFEST_FILE, _dump_json, _first_difference, results_form
    from fatigue_auction.validation.campaign.start import check_campaign

    where = str(design.path)
    out = design.out if out is None else out
    for cell in design.cells:
        try:
            scenario = cell_scenario(design, cell)
            options = cell_options(design, cell, scenario)
            if (
                options.get("engine") == "event"
                and (options["cadence"] or scenario.data["episode"].get("cadence")) == "cycle"
            ):
                raise ValueError(
                    "engine 'event' needs the event cadence (cadence = \"event\"); this cell's cadence is cycle"
                )
            check_campaign(scenario, cell.run["methods"], options)
        except ValueError as exc:  # (a ScenarioError names the key)
            raise ExperimentError(f"{where}: cell '{cell.name}': {exc}") from None
        manifest = cell_dir(out, cell) / MANIFEST_FILE
        if not manifest.exists():
            continue
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            raise ExperimentError(f"{manifest}: unreadable ({exc})") from None
        here, now = results_form(old), cell.run.get("results", FULL)
        if here != now:
            raise ExperimentError(
                f"{where}: cell '{cell.name}' already has results in {cell_dir(out, cell)} in the {here!r} form and "
                f"the design writes the {now!r} form; one directory holds one form: set options.results = "
                f'"{here}", or write the experiment to another directory (--out)'
            )
        new = json.loads(_dump_json({"scenario": scenario.data, "options": options}))
        for key in ("scenario", "options"):
            diff = _first_difference(old.get(key), new[key], key)
            if diff is not None:
                raise ExperimentError(
                    f"{where}: cell '{cell.name}' already has results in {cell_dir(out, cell)} run with another "
                    f"configuration: {diff}. The design would change this cell; undo the change, or write the "
                    f"experiment to another directory (--out)"
                )
        seeds = {(e["method"], e["episode"]): e["seed"] for e in old.get("episodes", [])}
        for method in plugged_methods(cell.run["methods"])[0]:  # (a plugged allocator by its label)
            for episode in range(design.episodes):
                if seeds.get((method, episode)) not in (None, episode_seed(design.seed, episode)):
                    raise ExperimentError(
                        f"{where}: cell '{cell.name}' already has results in {cell_dir(out, cell)} run with "
                        f"another seed ('experiment.seed' changed?): episode {method}/{episode} has seed "
                        f"{seeds[method, episode]} there; undo the change, or write to another directory (--out)"
                    )


# ------------------------------------------------------------------------------------------ running


def run_experiment(
    design: Design,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    command: Sequence[str] | None = None,
) -> ExperimentResult:
    """Run every cell's campaign (``design.episodes`` episodes per method) into ``out/cells/<cell>/``
    (default ``design.out``; ``workers`` and ``scheduler`` as for ``start_campaign``) and record the design in
    ``out/experiment.json``. Everything is checked first (:func:`check_design`); a rerun resumes, skipping
    finished cells and episodes. Raises :class:`ExperimentError` for a bad design,
    :class:`~fatigue_auction.validation.campaign.engine.CampaignInterrupted` on Ctrl-C (finished episodes are
    kept)."""
    from fatigue_auction.validation.campaign.engine import CampaignError
    from fatigue_auction.validation.campaign.results import ResultsError
    from fatigue_auction.validation.campaign.start import start_campaign

    out = Path(out) if out is not None else design.out
    if workers is not None and workers < 1:
        raise ExperimentError(f"--workers: must be >= 1, got {workers}")
    check_design(design, out)
    write_plan(design, out)
    result = ExperimentResult(design, out)
    for i, cell in enumerate(design.cells, 1):
        scenario = cell_scenario(design, cell)
        options = cell_options(design, cell, scenario)
        methods = cell.run["methods"]
        if progress:
            print(
                f"cell {i}/{len(design.cells)} {cell.name}: {design.episodes * len(methods)} episodes of "
                f"{options['cycles'] or scenario.data['episode']['cycles']} cycles",
                file=sys.stderr,
            )
        try:
            result.campaigns[cell.name] = start_campaign(
                scenario,
                methods,
                design.episodes,
                design.seed,
                cell_dir(out, cell),
                options,
                workers=workers,
                scheduler=scheduler,
                progress=progress,
                command=command,
                results=cell.run.get("results", FULL),
            )
        except (ScenarioError, CampaignError, ResultsError) as exc:
            raise ExperimentError(f"{design.path}: cell '{cell.name}': {exc}") from None
    return result


def plan_record(design: Design) -> dict[str, Any]:
    """What ``experiment.json`` holds: the design as run and its cells (name, directory, levels, options)."""
    from fatigue_auction.twin.methods import plugged_methods

    return {
        "name": design.name,
        "design_file": str(design.path),
        "scenario": design.scenario_ref,
        "episodes": design.episodes,
        "seed": design.seed,
        "options": design.options,
        "factors": [{"key": f.key, "levels": list(f.levels)} for f in design.factors],
        "cells": [
            {
                "name": c.name,
                "dir": f"{CELLS}/{c.name}",
                "levels": dict(c.levels),
                "methods": plugged_methods(c.run["methods"])[0],  # as the results name them (a plugged one's label)
                "options": cell_options(design, c),
            }
            for c in design.cells
        ],
    }


def write_plan(design: Design, out: Path) -> Path:
    """Write ``out/experiment.json`` atomically (a rerun with a changed design rewrites it: the report
    compares the cells of the design last run)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / PLAN_FILE
    tmp = path.with_name(f".{PLAN_FILE}.tmp")
    tmp.write_text(json.dumps(plan_record(design), indent=2, default=str) + "\n")
    tmp.replace(path)
    return path


def read_plan(out: str | Path) -> dict[str, Any]:
    path = Path(out) / PLAN_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ExperimentError(f"{path}: not found (not a directory written by 'fatigue-auction experiment')") from None
