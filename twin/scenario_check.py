"""Scenario validation: everything an episode would refuse, checked before any episode starts.

:func:`check_scenario` builds every section an episode reads into the dataclass that consumes it (the
master's, the workflow's, the cell layout's, the safety parameters' and the fatigue set-up's), so each
value is checked by the same ``__post_init__`` the episode itself relies on, and adds the checks that span
sections (a task's station must exist in the cell). It starts no simulator and builds no FMU: the layout
and the safety parameters are plain data. ``fatigue-auction scenario``, ``run`` and ``sensitivity`` call it.
"""

from __future__ import annotations

from fatigue_auction.allocators.bids import BarrierConfig, BidConfig
from fatigue_auction.twin.breaks import BreaksConfig
from fatigue_auction.twin.episode_config import (
    AgentsConfig,
    EpisodeConfig,
    EpisodeOptions,
    HumanConfig,
    OracleConfig,
)
from fatigue_auction.twin.estimator import ObservationConfig
from fatigue_auction.twin.fatigue_setup import fatigue_model, fmu_parameters, rate_scale, spread_names, worse_when
from fatigue_auction.twin.layout import CellLayout
from fatigue_auction.twin.methods import barrier_of
from fatigue_auction.twin.pfl import PflParams
from fatigue_auction.twin.round_window import auction_section
from fatigue_auction.twin.safety import SafetyParams
from fatigue_auction.twin.scenario import Scenario, ScenarioError
from fatigue_auction.twin.semaphore import SemaphoreConfig
from fatigue_auction.twin.shield import ShieldConfig, split_method
from fatigue_auction.twin.workflow import WorkflowConfig

# The sections an episode builds from the scenario, with the dataclass that checks each.
SECTIONS = (
    ("episode", EpisodeConfig),
    ("agents", AgentsConfig),
    ("human", HumanConfig),
    ("semaphore", SemaphoreConfig),
    ("oracle", OracleConfig),
    ("bids", BidConfig),
    ("barrier", BarrierConfig),
    ("breaks", BreaksConfig),
    ("observation", ObservationConfig),
)


def check_scenario(scenario: Scenario, options: EpisodeOptions | None = None) -> None:
    """Raise :class:`ScenarioError`, naming the scenario's file and the dotted key, for the first value an
    episode of ``scenario`` run with ``options`` would refuse; return None if there is none."""
    options = options or EpisodeOptions()
    for name, cls in SECTIONS:
        scenario.section(name, cls)
    auction_section(scenario)  # the bid weights and the window
    humans, human = scenario.section("agents", AgentsConfig).humans, scenario.section("human", HumanConfig)
    for factors in ("load_factors", "time_factors"):
        human.factors(factors, humans, scenario.source)
    workflow = WorkflowConfig.from_scenario(scenario)
    layout = CellLayout.from_scenario(scenario)
    SafetyParams.from_scenario(scenario)
    PflParams.from_scenario(scenario)
    if not options.fatigue_fmu:  # a third-party FMU replaces the project's model
        fatigue_model(scenario)
    rate_scale(scenario)  # (without the FMU: the campaign's preflight warns once that one ignores it)
    # Against the model table here; against the FMU's model description in the campaign's preflight.
    fmu_parameters(scenario, options.fatigue_fmu, options.fmu_params)
    names = spread_names(scenario, options.fatigue_fmu)
    if names and scenario.section("shield", ShieldConfig).model == "conservative":
        worse_when(scenario, options.fatigue_fmu, names)
    check_shield(scenario, split_method(options.method)[1], options.fatigue_fmu)
    barrier_of(scenario, split_method(options.method)[0])
    for task, tt in workflow.tasks.items():
        # The cell raises on an unknown station only when a task is dispatched there, mid-episode.
        if tt.human_station and tt.human_station not in layout.stations:
            raise ScenarioError(
                f"{scenario.source}: workflow.tasks.{task}.human_station: '{tt.human_station}' "
                f"is not a human station of the cell (known: {', '.join(layout.stations)})"
            )
        if tt.robot_station and tt.robot_station not in layout.robot_stations:
            raise ScenarioError(
                f"{scenario.source}: workflow.tasks.{task}.robot_station: '{tt.robot_station}' "
                f"is not a robot station of the cell (known: {', '.join(layout.robot_stations)})"
            )
        if tt.joint and tt.human_station not in layout.handovers:
            raise ScenarioError(
                f"{scenario.source}: workflow.tasks.{task}.joint: joint work at '{tt.human_station}' needs a "
                f"hand-over point there, cell.handovers.{tt.human_station} (a robot station near the station's "
                "work point): without it the two share no workspace"
            )


def check_shield(scenario: Scenario, suffix: bool, fatigue_fmu: str | None = None) -> None:
    """The shield's section, and, when a shield is used (a method's suffix, or ``shield.enabled``) with the
    project's fatigue model, its limit against ``human.fatigue_start``, the offset every project FMU's fatigue
    starts at and never falls below (a third-party FMU's own start value is checked when an episode opens it)."""
    shield = scenario.section("shield", ShieldConfig)
    if suffix or shield.enabled:
        check_estimated(scenario, fatigue_fmu)
    if (suffix or shield.enabled) and not fatigue_fmu:
        red_min = scenario.section("semaphore", SemaphoreConfig).red_min
        offset = scenario.section("human", HumanConfig).fatigue_start
        shield.check_limit(red_min, offset, "human.fatigue_start", scenario.source)


def check_estimated(scenario: Scenario, fatigue_fmu: str | None = None) -> None:
    """The estimated shield's needs (``shield.model = "estimated"``): a wearable that measures
    (``observation.rate_hz`` > 0) and the project's 3CC-r model, whose parameters its particle filter estimates."""
    observation = scenario.section("observation", ObservationConfig)
    if scenario.section("shield", ShieldConfig).model != "estimated":
        return
    if fatigue_fmu or scenario.data["fatigue"]["model"] != "3ccr":
        raise ScenarioError(
            f"{scenario.source}: shield.model: 'estimated' estimates the 3CC-r model's F, R and r: it needs "
            f"fatigue.model = '3ccr' and no third-party FMU"
        )
    if not observation.rate_hz > 0:
        raise ScenarioError(
            f"{scenario.source}: observation.rate_hz: the estimated shield needs a wearable that measures (rate_hz > 0)"
        )
