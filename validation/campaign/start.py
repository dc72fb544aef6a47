"""Starting a co-simulation campaign: check -> preflight -> plan -> manifest -> run, in one function.

``fatigue-auction run`` calls :func:`start_campaign` once, the sensitivity analysis once per setting; a script
can call it the same way. Every input is checked before any episode starts: the scenario by the twin's
:func:`~fatigue_auction.twin.scenario_check.check_scenario`, the FMUs by the preflight (the project's are
built once, here, not in every worker; the FMU is opened once with the run's parameters, and its advisory
findings go into the manifest).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from fatigue_auction.twin.episode_config import AgentsConfig, EpisodeConfig, EpisodeOptions
from fatigue_auction.twin.fatigue_setup import fmu_hashes, parameter_spread, preflight, spread_names
from fatigue_auction.twin.methods import plugged_methods
from fatigue_auction.twin.scenario import Scenario
from fatigue_auction.twin.scenario_check import check_scenario, check_shield
from fatigue_auction.twin.shield import split_method
from fatigue_auction.validation.campaign.compact import FULL, check_form
from fatigue_auction.validation.campaign.engine import (
    CampaignError,
    CampaignResult,
    Manifest,
    plan_campaign,
    run_campaign,
)
from fatigue_auction.validation.campaign.episode import PrivacyConfig, episode_config, run_episode
from fatigue_auction.validation.campaign.keys import campaign_key, fingerprint


def check_campaign(scenario: Scenario, methods: Sequence[str], options: Mapping[str, Any]) -> None:
    """Raise :class:`~fatigue_auction.twin.scenario.ScenarioError` (naming the file and the key) or
    ``ValueError`` (an option) for anything an episode of the campaign would refuse."""
    check_scenario(scenario, EpisodeOptions(method=methods[0] if methods else "paper", **options))
    # (the first method's shield, above; any other method's here)
    check_shield(scenario, any(split_method(m)[1] for m in methods), options.get("fatigue_fmu"))
    scenario.section("privacy", PrivacyConfig)  # read by the episode function, not by the twin


def start_campaign(
    scenario: Scenario,
    methods: Sequence[str],
    episodes: int,
    seed: int,
    out: str | Path,
    options: Mapping[str, Any],
    *,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    command: Sequence[str] | None = None,
    key_file: str | Path | None = None,
    results: str = FULL,
) -> CampaignResult:
    """Run ``episodes`` episodes per method of ``scenario`` into ``out`` (a rerun resumes it). ``options`` are
    the fields of :class:`~fatigue_auction.twin.episode_config.EpisodeOptions` other than method and seed.

    Raises ``ScenarioError`` for a bad scenario, :class:`CampaignError` for a campaign that cannot start (an
    FMU that fails its checks, bad specs, an unusable cluster), both before any episode runs;
    ``CampaignInterrupted`` on Ctrl-C (finished episodes are kept).

    A method may be a plugged allocator (``module:function``, or an installed entry point's name, each also
    with the shield's suffix): it is imported and checked here, its episodes are named by its label
    (``module.function``) and the manifest records its import path, package, version and source hash.

    A scenario that pseudonymises the humans gets the campaign's key from
    :func:`~fatigue_auction.validation.campaign.keys.campaign_key` (``key_file``: where to keep a generated
    one); the manifest records its fingerprint only. ``results`` is the results form (``full`` or ``compact``,
    :mod:`~fatigue_auction.validation.campaign.compact`); a directory holds one form."""
    try:
        check_form(results, "results form")
    except ValueError as exc:
        raise CampaignError(str(exc)) from None
    check_campaign(scenario, methods, options)
    try:
        methods, plugged = plugged_methods(methods)  # a plugged allocator by its label, as the results name it
    except ValueError as exc:
        raise CampaignError(str(exc)) from None
    try:
        checked = preflight(scenario, options)
    except (ValueError, RuntimeError) as exc:
        raise CampaignError(str(exc)) from None
    key = None
    if scenario.section("privacy", PrivacyConfig).pseudonymise:
        try:
            key = campaign_key({"scenario": scenario.data, "options": dict(options), "seed": seed}, key_file)
        except (OSError, ValueError) as exc:
            raise CampaignError(f"pseudonym key: {exc}") from None
    config = episode_config(scenario, options, key, results)
    if plugged:
        config["allocators"] = {
            label: {"target": p.target, "import_root": p.import_root} for label, p in plugged.items()
        }
    specs = plan_campaign(methods, episodes, seed, config)
    manifest = Manifest(
        scenario=scenario.data,
        options=dict(options),
        fmu_hashes=fmu_hashes(checked.paths),
        fmu_findings=checked.advisories,
        command=list(sys.argv if command is None else command),
        pseudonym_key=fingerprint(key) if key is not None else "",
        allocators={label: p.record() for label, p in plugged.items()},
        results=results,
        parameter_draws=parameter_draws(scenario, options),
    )
    return run_campaign(
        run_episode,
        specs,
        out,
        workers=workers,
        scheduler=scheduler,
        manifest=manifest,
        progress=progress,
        episode_s=episode_seconds(scenario, options),
    )


def parameter_draws(scenario: Scenario, options: Mapping[str, Any]) -> Callable[[int], dict[str, Any]] | None:
    """What the scenario's parameter spread draws for an episode's seed, for the manifest (None without a
    spread): the distribution, its cv and, per human, each parameter's multiplier (as the episode draws them,
    :meth:`~fatigue_auction.twin.spread.ParameterSpread.multipliers`)."""
    names = spread_names(scenario, options.get("fatigue_fmu"))
    if not names:
        return None
    spread = parameter_spread(scenario)
    humans = scenario.section("agents", AgentsConfig).humans

    def draws(seed: int) -> dict[str, Any]:
        return {
            "distribution": "log-normal multiplier, mean 1",
            "cv": spread.cv,
            "humans": spread.multipliers(seed, humans, names),
        }

    return draws


def episode_seconds(scenario: Scenario, options: Mapping[str, Any]) -> float:
    """Simulated seconds of each of the campaign's episodes (its cycles, the option's or the scenario's, times
    the step), for the progress bar over simulated time."""
    episode = scenario.section("episode", EpisodeConfig)
    return (options.get("cycles") or episode.cycles) / episode.frequency_hz
