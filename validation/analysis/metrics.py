"""Per-episode metrics (throughput, fatigue, utilisation, safety, energy and CO2, auction latency and optimality
ratio), computed from the logged cycles and tasks only.

Every figure of a report traces back to these columns; nothing here reads the simulator.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from fatigue_auction.allocators.agents import JOINT, AgentKind
from fatigue_auction.twin.cycle_class import CONTACT_TOLERANCE_M, CYCLE_CLASSES

SLOPE_CYCLES = 1000  # the study fits the fatigue slope over the first 1000 cycles
# Episode-summary columns that equal another by construction when every product is one task: the product one ->
# the task one it repeats.
PRODUCT_AS_TASK = {
    "products_per_hour": "tasks_per_hour",
    "products_per_hour_steady": "tasks_per_hour_steady",
    "products_done": "tasks_done",
    "products_done_steady": "tasks_done_steady",
}


def same_by_construction(scenario: Mapping[str, Any]) -> dict[str, str]:
    """The metrics that episodes of ``scenario`` (its data, as a run's manifest records it) cannot tell apart from
    another, each mapped to that other one: the product metrics to the task metrics when every product is one
    task (:attr:`~fatigue_auction.twin.workflow.WorkflowConfig.one_task_per_product`). Reports show them once."""
    from fatigue_auction.twin.scenario import Scenario, ScenarioError
    from fatigue_auction.twin.workflow import WorkflowConfig

    try:
        workflow = Scenario(scenario).section("workflow", WorkflowConfig)
    except (ScenarioError, TypeError, ValueError):  # not a scenario this version reads: claim nothing
        return {}
    return dict(PRODUCT_AS_TASK) if workflow.one_task_per_product else {}


def throughput(
    cycles: Mapping[str, np.ndarray], tasks: Mapping[str, list], h: float, warmup_s: float
) -> dict[str, float]:
    """Tasks and products per hour over the whole episode and in steady state, i.e. over the time after the
    warm-up ``warmup_s`` (completions at or before it are left out, and so is the warm-up's time).

    From the logged tables only: tasks by their ``done_t``, products by the cycles' ``products_done``
    counter at the last cycle that ends at or before the warm-up. The steady-state figures are NaN when the
    episode ends before the warm-up does."""
    n = len(cycles["t"])
    end_s = n * h
    done_t = np.asarray(tasks["done_t"], float)
    products = np.asarray(cycles["products_done"])
    products_end = int(products[-1]) if n else 0
    before = np.asarray(cycles["t"], float) <= warmup_s + 1e-9  # (t is the end of a step: float sums)
    products_warm = int(products[before][-1]) if before.any() else 0
    tasks_steady = int(np.sum(done_t > warmup_s + 1e-9))
    steady_h = (end_s - warmup_s) / 3600.0
    return {
        "warmup_s": float(warmup_s),
        "tasks_per_hour": done_t.size / (end_s / 3600.0) if n else math.nan,
        "products_per_hour": products_end / (end_s / 3600.0) if n else math.nan,
        "tasks_done_steady": tasks_steady,
        "products_done_steady": products_end - products_warm,
        "tasks_per_hour_steady": tasks_steady / steady_h if steady_h > 0 else math.nan,
        "products_per_hour_steady": (products_end - products_warm) / steady_h if steady_h > 0 else math.nan,
    }


def contacts(cycles: Mapping[str, ArrayLike]) -> dict[str, np.ndarray]:
    """Per cycle, from the logged distances and speeds alone (not the classes): ``unintended`` a contact of a
    robot-human pair under speed and separation monitoring, ``intended`` the joint partners in contact at or
    below the power-and-force-limiting cap, ``above_pfl`` the partners in contact above it. A collision is an
    unintended contact or one above the cap; the cycle classes the cell logged must say the same (a check of
    the log, two paths to one answer). Tables written before the PFL columns have none of the latter."""
    n = len(np.asarray(cycles["t"]))
    ssm = np.asarray(cycles.get("ssm_distance", cycles["min_distance"]), float)
    none = np.full(n, math.inf)
    pfl = np.asarray(cycles.get("pfl_distance", none), float)
    speed = np.asarray(cycles.get("pfl_speed", np.zeros(n)), float)
    v_max = np.asarray(cycles.get("pfl_v_max", none), float)
    partner = pfl <= CONTACT_TOLERANCE_M  # (inf: no PFL pair, no contact)
    return {
        "unintended": ssm <= CONTACT_TOLERANCE_M,
        "intended": partner & (speed <= v_max),
        "above_pfl": partner & ~(speed <= v_max),
    }


def episode_metrics(
    cycles: Mapping[str, np.ndarray],
    tasks: Mapping[str, list],
    rounds: Mapping[str, list],
    h: float,
    grid_kg_co2_per_kwh: float,
    n_robots: int = 1,
    n_humans: int = 1,
    warmup_s: float = 0.0,
    proposals: Mapping[str, list] | None = None,
    limit: float | None = None,
) -> dict[str, float]:
    """The episode summary row: throughput (whole episode and after the warm-up ``warmup_s``, see
    :func:`throughput`), fatigue, utilisation, safety, energy, auction figures.

    Utilisation is per agent (the share of agent-cycles at work); the study's "active cycles" are cycles in
    which a robot executed work."""
    n = len(cycles["t"])
    minutes = n * h / 60.0
    fatigue = np.asarray(cycles["fatigue"], float)
    colour = np.asarray(cycles["semaphore"])
    klass = np.asarray(cycles["cycle_class"])
    collision = klass == CYCLE_CLASSES.index("collision")
    intended = klass == CYCLE_CLASSES.index("intended_contact")
    touch = contacts(cycles)
    violation = collision | (klass == CYCLE_CLASSES.index("separation_violation"))
    robot_active = np.asarray(cycles["robot_active"], bool)
    human_state = np.asarray(cycles["human_state"])
    d = np.asarray(cycles["min_distance"], float)
    energy = float(np.sum(cycles["robot_energy_j"]))
    agents = list(tasks["agent"])
    robot_tasks = sum(1 for a in agents if a == AgentKind.ROBOT)
    products = int(cycles["products_done"][-1]) if n else 0
    head = min(SLOPE_CYCLES, n)
    slope = float(stats.linregress(np.arange(head), fatigue[:head]).slope) if head >= 2 else math.nan
    ratio = np.asarray(rounds.get("ratio", []), float)
    ratio = ratio[np.isfinite(ratio)]
    finite_d = d[np.isfinite(d)]
    return {
        "cycles": n,
        "sim_minutes": minutes,
        "active_cycles_per_min": float(robot_active.sum() / minutes),
        "tasks_per_min": len(agents) / minutes,
        "products_per_min": products / minutes,
        "products_done": products,
        "tasks_done": len(agents),
        "robot_tasks": robot_tasks,
        **throughput(cycles, tasks, h, warmup_s),
        "human_tasks": sum(1 for a in agents if a == AgentKind.HUMAN),
        "joint_tasks": sum(1 for a in agents if a == JOINT),
        "mean_fatigue": float(fatigue.mean()),
        "final_fatigue": float(fatigue[-1]),
        "fatigue_slope_per_cycle": slope,
        "share_green": float(np.mean(colour == 0)),
        "share_orange": float(np.mean(colour == 1)),
        "share_red": float(np.mean(colour == 2)),
        "robot_utilisation_pct": 100.0 * float(np.mean(cycles["robots_active"])) / n_robots,
        "human_utilisation_pct": 100.0 * float(np.mean(cycles["humans_working"])) / n_humans,
        "human_busy_pct": 100.0 * float(np.mean(human_state > 0)),
        # Collisions only: unintended contact, or joint partners in contact above the PFL cap.
        "collision_free_pct": 100.0 * (1.0 - float(collision.mean())),
        # Contact the joint task intends (its partners, the robot at or below the PFL cap), and nothing worse.
        "intended_contact_pct": 100.0 * float(intended.mean()),
        "separation_compliance_pct": 100.0 * (1.0 - float(violation.mean())),
        "collisions": int(collision.sum()),
        "intended_contacts": int(intended.sum()),
        "contacts_above_pfl": int(touch["above_pfl"].sum()),
        "unintended_contacts": int(touch["unintended"].sum()),
        "separation_violations": int(violation.sum() - collision.sum()),
        "min_distance_m": float(finite_d.min()) if finite_d.size else math.nan,
        "min_distance_p5_m": float(np.percentile(finite_d, 5)) if finite_d.size else math.nan,
        "robot_energy_j": energy,
        "energy_per_robot_task_j": energy / robot_tasks if robot_tasks else math.nan,
        "energy_per_product_j": energy / products if products else math.nan,
        "co2_kg": energy / 3.6e6 * grid_kg_co2_per_kwh,
        "co2_per_product_g": 1e3 * energy / 3.6e6 * grid_kg_co2_per_kwh / products if products else math.nan,
        "auction_rounds": len(rounds.get("cycle", [])),
        "rounds_checked": int(ratio.size),
        "ratio_mean": float(ratio.mean()) if ratio.size else math.nan,
        "ratio_min": float(ratio.min()) if ratio.size else math.nan,
        **shift_metrics(cycles, tasks, h),
        **shield_metrics(proposals),
        **({} if limit is None else limit_metrics(cycles, limit)),
    }


def limit_metrics(cycles: Mapping[str, np.ndarray], limit: float) -> dict[str, float]:
    """The episode against the fatigue shield's limit (the scenario's ``threshold - margin``, shielded or not):
    whether the most tired human's fatigue passed it in any cycle (``limit_violation``, 0 or 1) and the share of
    cycles in which it was above it. Compared in the stored precision: a value at or below the limit stays at
    or below it when stored as float32."""
    fatigue = np.asarray(cycles["fatigue"])
    above = fatigue > np.asarray(limit, dtype=fatigue.dtype)
    return {
        "shield_limit": float(limit),
        "limit_violation": int(above.any()),
        "time_above_limit_pct": 100.0 * float(above.mean()) if above.size else math.nan,
    }


def shield_metrics(proposals: Mapping[str, list] | None) -> dict[str, float]:
    """The shield's interventions (the proposals table): the share of the human proposals, i.e. of the human
    bundles the method would choose without the shield, that the shielded allocation does not give (NaN
    without a shield, or without a proposal), and how many the shield found above its limit."""
    intervened = np.asarray((proposals or {}).get("intervened", []), bool)
    admissible = np.asarray((proposals or {}).get("admissible", []), bool)
    return {
        "human_proposals": int(intervened.size),
        "interventions": int(intervened.sum()),
        "proposals_refused": int((~admissible).sum()),
        "intervention_rate_pct": 100.0 * float(intervened.mean()) if intervened.size else math.nan,
    }


def jain_index(values: ArrayLike) -> float:
    """Jain's fairness index (sum x)^2 / (n sum x^2): 1 when all are equal, 1/n when one has everything."""
    x = np.asarray(values, float)
    square = float(np.sum(x * x))
    return float(np.sum(x)) ** 2 / (x.size * square) if x.size and square > 0 else math.nan


def human_fatigue_columns(names: Iterable[str]) -> list[str]:
    """The per-human fatigue columns (``human<k>_fatigue``, in cells of several humans) among ``names``, by k."""
    each = [n for n in names if re.fullmatch(r"human\d+_fatigue", n)]
    return sorted(each, key=lambda n: int(n[len("human") : -len("_fatigue")]))


def shift_metrics(cycles: Mapping[str, np.ndarray], tasks: Mapping[str, list], h: float) -> dict[str, float]:
    """What a shift is judged by, from the logged tables only: the peak of the semaphore's scalar (the most
    tired human's fatigue) over the episode, the share of time any human was red, Jain's index of the humans'
    mean fatigue (each human's own column, ``human<k>_fatigue``, in cells of several; 1 for one human), the
    mean number of pending tasks, and per agent the share of the episode spent on finished tasks (from their
    start, travel included, to their end: ``busy_pct_<agent>``)."""
    fatigue = np.asarray(cycles["fatigue"], float)
    n = fatigue.size
    each = human_fatigue_columns(cycles)
    means: ArrayLike = np.array([np.mean(cycles[k]) for k in each]) if each else np.array([fatigue.mean()]) if n else []
    busy: dict[str, float] = {}
    for agents, start, done in zip(tasks["agent_id"], tasks["start_t"], tasks["done_t"], strict=True):
        for agent in agents.split("+"):  # both agents of a joint task are busy with it
            busy[agent] = busy.get(agent, 0.0) + (done - start)
    return {
        "peak_fatigue": float(fatigue.max()) if n else math.nan,
        "pct_time_above_red": 100.0 * float(np.mean(np.asarray(cycles["semaphore"]) == 2)) if n else math.nan,
        "jain_fatigue": jain_index(means),
        "mean_queue": float(np.mean(cycles["pending"])) if n else math.nan,
        **{f"busy_pct_{agent}": 100.0 * seconds / (n * h) for agent, seconds in sorted(busy.items())},
    }
