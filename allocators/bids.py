"""Bid models: turn a bundle's physical terms (time, energy, predicted fatigue, ...) into a bid value.

The twin measures the terms (robot time and energy from its trajectories, the human's fatigue from the FMU
look-ahead); this module only weighs them, so every decision can be explained term by term. Two models:

- ``fatigue_aware`` (the design): bid = sum of task values - cost, where
  robot cost = w1 time/time_ref + w2 energy/energy_ref + proximity penalty, and
  human cost = sum over the bundle's tasks of (w3 predicted fatigue after that task + w4 complexity/2).
  A robot bundle that shares travel costs less than its parts; a human bundle accumulates fatigue, so it is
  worth less than its parts.
- ``paper_literal``: the study's formulas as printed and maximised, B_r = w1 tau + w2 e and
  B_h = w3 f_h + w4 c per task, summed over the bundle (tau and e normalised as above so the units meet).
  It gives a more fatigued human a higher bid, i.e. more work: kept to reproduce that finding.

The ``paper_barrier`` method prices the design's human bids with a :class:`FatigueBarrier` as well: a cost of the
bundle's predicted peak fatigue that rises without bound at the shield's limit, in the bid's fatigue term.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

# The columns of an explained bid; costs are stored as positive numbers and subtracted (fatigue_aware) or,
# in the paper's literal model, added.
TERMS = ("value", "time", "energy", "proximity", "fatigue", "complexity")


def _check(ok: bool, field: str, message: str) -> None:
    # ValueError whose message starts with the field: the scenario loader adds file and section.
    if not ok:
        raise ValueError(f"{field}: {message}")


@dataclass(frozen=True)
class BidWeights:
    """The study's Table 1 weights (values in the scenario's [auction] section)."""

    w1: float  # robot time
    w2: float  # robot energy
    w3: float  # human fatigue
    w4: float  # human complexity

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w3", "w4"):
            _check(np.isfinite(getattr(self, name)) and getattr(self, name) >= 0, name, "must be finite and >= 0")


@dataclass(frozen=True)
class BidConfig:
    """How bundles are formed and bids normalised (the scenario's [bids] section)."""

    model: Literal["fatigue_aware", "paper_literal"]
    bundle_size: int
    group_limit: int
    value_base: float
    value_wait_per_s: float
    time_ref_s: float
    energy_ref_j: float
    proximity_weight: float
    proximity_radius_m: float

    def __post_init__(self) -> None:
        _check(self.bundle_size >= 1, "bundle_size", "must be >= 1")
        _check(self.group_limit >= 1, "group_limit", "must be >= 1")
        _check(self.value_base > 0, "value_base", "must be > 0")
        _check(self.value_wait_per_s >= 0, "value_wait_per_s", "must be >= 0")
        _check(self.time_ref_s > 0, "time_ref_s", "must be > 0")
        _check(self.energy_ref_j > 0, "energy_ref_j", "must be > 0")
        _check(self.proximity_weight >= 0, "proximity_weight", "must be >= 0")
        _check(self.proximity_radius_m > 0, "proximity_radius_m", "must be > 0")

    def task_value(self, waited_s: float) -> float:
        return self.value_base + self.value_wait_per_s * (waited_s if waited_s > 0.0 else 0.0)  # max(0, waited)

    def task_values(self, now: float, ready_t: Sequence[float]) -> list[float]:
        """``[self.task_value(now - r) for r in ready_t]`` without a call per task (a round prices them all)."""
        base, per_s = self.value_base, self.value_wait_per_s
        return [base + per_s * (w if (w := now - r) > 0.0 else 0.0) for r in ready_t]


@dataclass(frozen=True)
class BarrierConfig:
    """The fatigue barrier of the ``paper_barrier`` method (the scenario's [barrier] section); its limit is the
    shield's (``shield.threshold - shield.margin``), so that the priced and the enforced limit are one."""

    weight: float  # the cost where the bundle's peak has gone 1 - 1/e (63 %) of the way from onset to limit
    onset: float  # predicted peaks at or below it cost nothing

    def __post_init__(self) -> None:
        _check(math.isfinite(self.weight) and self.weight > 0, "weight", "must be finite and > 0")
        _check(math.isfinite(self.onset) and 0 <= self.onset < 1, "onset", "must be in [0, 1)")

    def at(self, limit: float) -> FatigueBarrier:
        """The barrier up to the shield's ``limit``; a ValueError naming ``onset`` unless it lies below it."""
        _check(self.onset < limit, "onset", f"must lie below the shield's limit {limit:g}, got {self.onset:g}")
        return FatigueBarrier(self.weight, self.onset, limit)


@dataclass(frozen=True)
class FatigueBarrier:
    """A cost on a human bundle's predicted peak fatigue p that rises without bound as p approaches ``limit``:
    0 up to ``onset``, ``weight * ln((limit - onset) / (limit - p))`` between, infinite at and above the limit (a
    bid that cannot win). A bundle's value (1.5 and more per task) then falls below zero, and below a robot's
    bid, before its peak reaches the limit: the auction itself keeps the human under it."""

    weight: float
    onset: float
    limit: float

    def cost(self, peak: float) -> float:
        if peak <= self.onset:
            return 0.0
        if not peak < self.limit:  # (NaN too: no peak known is no admissible bundle)
            return math.inf
        return self.weight * math.log((self.limit - self.onset) / (self.limit - peak))


class PricedBid(NamedTuple):
    """One agent's bid on one bundle, with the terms that make it up (all >= 0)."""

    bid: float
    terms: tuple[float, ...]  # in TERMS order


def robot_costs(
    time_s: float,
    energy_j: float,
    human_distance_m: Sequence[float],
    weights: BidWeights,
    config: BidConfig,
) -> tuple[float, float, float]:
    """The robot bid's cost terms (time, energy, proximity); they depend on the bundle's geometry only, so a
    round builder can keep them while the bundle's values change with the tasks' waiting time."""
    time_term = weights.w1 * time_s / config.time_ref_s
    energy_term = weights.w2 * energy_j / config.energy_ref_j
    if config.model == "paper_literal":
        return time_term, energy_term, 0.0
    proximity = config.proximity_weight * sum(max(0.0, 1.0 - d / config.proximity_radius_m) for d in human_distance_m)
    return time_term, energy_term, proximity


def robot_bid_valued(value: float, costs: tuple[float, float, float], config: BidConfig) -> PricedBid:
    """A robot's bid on a bundle from the bundle's value (its tasks' summed values) and its :func:`robot_costs`
    (travel shared inside the bundle)."""
    time_term, energy_term, proximity = costs
    if config.model == "paper_literal":
        return PricedBid(time_term + energy_term, (0.0, time_term, energy_term, 0.0, 0.0, 0.0))
    return PricedBid(value - time_term - energy_term - proximity, (value, time_term, energy_term, proximity, 0.0, 0.0))


def human_bid_valued(
    value: float,
    complexity: Sequence[int],
    fatigue_now: float,
    fatigue_after: Sequence[float],
    weights: BidWeights,
    config: BidConfig,
    barrier: FatigueBarrier | None = None,
) -> PricedBid:
    """The human's bid on a bundle from the bundle's value (its tasks' summed values); ``fatigue_after[i]`` is the
    predicted fatigue after its i-th task (one entry per task, unchecked). A ``barrier`` adds its cost of the
    bundle's predicted peak (the largest ``fatigue_after``) to the fatigue term."""
    if config.model == "paper_literal":
        fatigue_term = weights.w3 * fatigue_now * len(complexity)
        complexity_term = weights.w4 * float(sum(complexity))
        return PricedBid(fatigue_term + complexity_term, (0.0, 0.0, 0.0, 0.0, fatigue_term, complexity_term))
    fatigue_term = weights.w3 * float(sum(fatigue_after))
    if barrier is not None:
        fatigue_term += barrier.cost(max(fatigue_after))
    complexity_term = weights.w4 * float(sum(complexity)) / 2.0
    return PricedBid(value - fatigue_term - complexity_term, (value, 0.0, 0.0, 0.0, fatigue_term, complexity_term))


def joint_bid_valued(
    value: float,
    robot: tuple[float, float, float],
    complexity: Sequence[int],
    fatigue_now: float,
    fatigue_after: Sequence[float],
    weights: BidWeights,
    config: BidConfig,
    barrier: FatigueBarrier | None = None,
) -> PricedBid:
    """A human and a robot's joint bid on one task: the task's value less the robot's costs (``robot``:
    :func:`robot_costs` of the whole joint time, its proximity term left out since the robot works beside its
    partner by design) and the human's (its fatigue after the joint work, at the joint mode's loads, and the
    task's complexity; with a ``barrier``, its cost too). In the paper's literal model the two literal bids add
    up."""
    time_term, energy_term, _ = robot
    human = human_bid_valued(value, complexity, fatigue_now, fatigue_after, weights, config, barrier)
    fatigue_term, complexity_term = human.terms[4], human.terms[5]
    if config.model == "paper_literal":
        return PricedBid(
            time_term + energy_term + human.bid, (0.0, time_term, energy_term, 0.0, fatigue_term, complexity_term)
        )
    return PricedBid(
        human.bid - time_term - energy_term, (value, time_term, energy_term, 0.0, fatigue_term, complexity_term)
    )
