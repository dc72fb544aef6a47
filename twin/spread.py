"""Per-person fatigue parameters: the scenario's ``[human] parameter_spread`` and the multipliers it draws.

No table's parameters are anyone's: each person's F, R and r (or a model's other named parameters) differ from
the nominal ones. ``parameter_spread = { cv = 0.2 }`` draws, per human and per episode (a shift), one
multiplier per parameter from a log-normal distribution with **mean 1** and coefficient of variation ``cv``:
``m = exp(sigma z - sigma^2 / 2)``, ``sigma^2 = ln(1 + cv^2)``, z standard normal. (Mean 1, not median 1: the
average person is the table's, and the multiplier's own CV is exactly ``cv``.) A person's multiplier is the
same for all of the person's body regions (a trait of the person, not of a muscle group), and the parameters
are drawn independently of each other.

The draws come from the episode's seed by a stream of their own (``SeedSequence(seed).spawn(2)[1]``; the
workflow's tasks use the first), so a spread changes no task, and ``cv = 0`` draws nothing at all: every table
is then the one without a spread. Which parameters: ``parameters`` (empty: the model table's ``spread`` entry,
F, R and r for the 3CC-r model); a third-party FMU needs them named.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np

from fatigue_auction.twin.scenario import require

MAX_CV = 1.0  # beyond it a log-normal's tail dominates its mean: no longer a spread around a nominal person


@dataclass(frozen=True)
class ParameterSpread:
    cv: float = 0.0
    parameters: list[str] = field(default_factory=list)  # empty: the model table's (3CC-r: F, R, r)

    def __post_init__(self) -> None:
        require(0.0 <= self.cv <= MAX_CV, "cv", f"must be in [0, {MAX_CV:g}], got {self.cv!r}")
        require(
            len(set(self.parameters)) == len(self.parameters) and all(self.parameters),
            "parameters",
            f"must name each parameter once, got {self.parameters!r}",
        )

    @property
    def active(self) -> bool:
        return self.cv > 0.0

    @property
    def sigma(self) -> float:
        """The standard deviation of ln m."""
        return math.sqrt(math.log1p(self.cv * self.cv))

    def quantile(self, q: float) -> float:
        """The multiplier's ``q`` quantile (``0 < q < 1``)."""
        if not 0.0 < q < 1.0:
            raise ValueError(f"a quantile must be in (0, 1), got {q!r}")
        s = self.sigma
        return math.exp(s * NormalDist().inv_cdf(q) - s * s / 2.0)

    def multipliers(self, seed: int, humans: int, names: Sequence[str]) -> list[dict[str, float]]:
        """Per human (in order), the multiplier of each named parameter in the episode of ``seed``."""
        if not self.active:
            return [dict.fromkeys(names, 1.0) for _ in range(humans)]
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        z = rng.standard_normal((humans, len(names)))
        s = self.sigma
        m = np.exp(s * z - s * s / 2.0)
        return [{name: float(v) for name, v in zip(names, row, strict=True)} for row in m]
