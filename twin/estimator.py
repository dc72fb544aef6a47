"""Online estimation of a person's 3CC-r parameters and state: the wearable's observation model and a particle
filter per human, for the shield's ``estimated`` model (``shield.model = "estimated"``).

The observation (the scenario's ``[observation]`` section): every ``1 / rate_hz`` seconds a wearable measures
each of the human's body regions' fatigue (the FMU's ``fatigue`` output of that region, e.g. from surface EMG
per muscle group) with additive Gaussian noise of standard deviation ``noise_sd``. The filter sees those
measurements and the loads the cell gives the human, never the human's state or parameters.

The filter: ``particles`` particles, each a person (log multipliers of F, R and r, shared by all of the
person's regions, as the spread draws them, :mod:`.spread`) with a state per region (MF). Its prior is the
scenario's spread around the nominal parameters (read from the model units, so the preset table stays the one
source); its process is the 3CC-r model in the fast-controller limit (``LD, LR -> infinity``; the reference
notes' exact update for a load constant over a step: at rest ``MF <- MF exp(-r R d)``, at work
``MF <- F TL / R + (MF - F TL / R) exp(-R d)``), exact for any step length, which the FMU with LD = LR = 10
follows within about 1e-3 (its active units relax for a fraction of a second after work). The process assumes
the capacity suffices (``1 - MF >= TL``), as it always does under a shield's limit for the project's loads.
Each measurement weighs the particles by its Gaussian likelihood with variance ``noise_sd^2 + model_sd^2``
(``model_sd``: the process's own error, so that a noise-free wearable does not collapse the filter onto a
model the FMU does not follow exactly); when the effective sample size falls below half the particles, they
are resampled (systematic) and their log multipliers roughened by ``jitter`` (so that the parameters, which
the process never changes, do not collapse onto a few values).

The shield admits a plan only if the ``shield.quantile`` quantile of its peak over the particles (weighted)
stays at or below the limit: :meth:`ParticleFilter.peaks`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fatigue_auction.twin.scenario import require

PARAMETERS = ("F", "R", "r")  # the filter's unknowns, per person


@dataclass(frozen=True)
class ObservationConfig:
    rate_hz: float = 0.0  # measurements per second; 0: no wearable
    noise_sd: float = 0.005  # of each region's measured fatigue
    model_sd: float = 0.002  # the filter's allowance for its own process error
    particles: int = 256
    jitter: float = 0.02  # sd of the roughening of the log multipliers after a resampling

    def __post_init__(self) -> None:
        require(0 <= self.rate_hz < math.inf, "rate_hz", "must be a finite number >= 0 (0: no wearable)")
        require(0 <= self.noise_sd < 1, "noise_sd", "must be in [0, 1)")
        require(0 < self.model_sd < 1, "model_sd", "must be in (0, 1)")
        require(self.particles >= 16, "particles", "must be >= 16")
        require(0 <= self.jitter < 1, "jitter", "must be in [0, 1)")

    def every(self, h: float) -> int:
        """Cycles between measurements (the wearable's period on the step grid)."""
        return max(1, round(1.0 / (self.rate_hz * h)))


@dataclass(frozen=True)
class Nominal:
    """A region's nominal 3CC-r parameters (F with the rate scale in it) and output offset."""

    F: float
    R: float
    r: float
    offset: float
    rest_threshold: float


class ParticleFilter:
    """One human's filter over its regions ``nominal`` (region -> :class:`Nominal`), starting at ``mf0`` (each
    region's MF) with the prior log multipliers drawn from a log-normal of mean 1 and ``cv``."""

    def __init__(
        self,
        nominal: Mapping[str, Nominal],
        mf0: Mapping[str, float],
        cv: float,
        config: ObservationConfig,
        rng: np.random.Generator,
    ) -> None:
        self.regions = list(nominal)
        self.nominal, self.config, self._rng = nominal, config, rng
        n = config.particles
        s2 = math.log1p(cv * cv)
        self.log_m = rng.standard_normal((n, len(PARAMETERS))) * math.sqrt(s2) - s2 / 2.0
        self.mf = np.array([[mf0[r]] * n for r in self.regions])  # regions x particles
        self.weights = np.full(n, 1.0 / n)
        self.loads = dict.fromkeys(self.regions, 0.0)
        self._rates()

    def _rates(self) -> None:
        m = np.exp(self.log_m)
        self._F = np.array([self.nominal[r].F * m[:, 0] for r in self.regions])
        self._R = np.array([self.nominal[r].R * m[:, 1] for r in self.regions])
        self._r = np.array([self.nominal[r].r * m[:, 2] for r in self.regions])
        self._offset = np.array([[self.nominal[r].offset] for r in self.regions])

    def multipliers(self) -> np.ndarray:
        """The particles' multipliers of F, R, r (particles x 3)."""
        return np.exp(self.log_m)

    def set_loads(self, loads: Mapping[str, float]) -> None:
        """The loads per region (as the human's units receive them) from now on."""
        self.loads = {r: float(loads.get(r, 0.0)) for r in self.regions}

    def advance(self, d: float) -> None:
        """The process over ``d`` seconds at the current loads."""
        self.mf = self._advance(self.mf, [self.loads[r] for r in self.regions], d)

    def _advance(self, mf: np.ndarray, loads: Sequence[float], d: float) -> np.ndarray:
        out = np.empty_like(mf)
        for i, (r, tl) in enumerate(zip(self.regions, loads, strict=True)):
            if tl <= self.nominal[r].rest_threshold:
                out[i] = mf[i] * np.exp(-self._r[i] * self._R[i] * d)
            else:
                ss = self._F[i] * tl / self._R[i]
                out[i] = ss + (mf[i] - ss) * np.exp(-self._R[i] * d)
        return out

    def fatigue(self) -> np.ndarray:
        """Each particle's fatigue output per region (regions x particles)."""
        return self._offset + (1.0 - self._offset) * self.mf

    def update(self, measured: Mapping[str, float]) -> None:
        """Weigh the particles by one measurement of each region's fatigue; resample when they degenerate."""
        c = self.config
        var = c.noise_sd**2 + c.model_sd**2
        z = np.array([measured[r] for r in self.regions])[:, None]
        log_w = np.log(self.weights) - ((self.fatigue() - z) ** 2).sum(axis=0) / (2.0 * var)
        log_w -= log_w.max()
        w = np.exp(log_w)
        self.weights = w / w.sum()
        if 1.0 / float(np.sum(self.weights**2)) < 0.5 * len(self.weights):
            self._resample()

    def _resample(self) -> None:
        n = len(self.weights)
        positions = (self._rng.random() + np.arange(n)) / n
        index = np.minimum(np.searchsorted(np.cumsum(self.weights), positions), n - 1)
        self.log_m = self.log_m[index] + self.config.jitter * self._rng.standard_normal(self.log_m[index].shape)
        self.mf = self.mf[:, index]
        self.weights = np.full(n, 1.0 / n)
        self._rates()

    def quantile(self, values: np.ndarray, q: float) -> float:
        """The weighted ``q`` quantile of per-particle ``values``."""
        order = np.argsort(values)
        cum = np.cumsum(self.weights[order])
        return float(values[order][min(int(np.searchsorted(cum, q)), len(values) - 1)])

    def peaks(self, plans: Sequence[Sequence[tuple[float, Mapping[str, float], float]]], q: float) -> list[float]:
        """Per plan of (rest s, loads per region, loaded s) segments from now, the ``q`` quantile over the
        particles of its peak fatigue (the largest region's, now included; in the process's limit the fatigue
        is monotone within a segment, so its peak is at a segment's end)."""
        now = self.fatigue().max(axis=0)
        out = []
        for plan in plans:
            mf, peak = self.mf, now.copy()
            for rest, loads, work in plan:
                if rest > 0:
                    mf = self._advance(mf, [0.0] * len(self.regions), rest)
                mf = self._advance(mf, [float(loads.get(r, 0.0)) for r in self.regions], work)
                peak = np.maximum(peak, (self._offset + (1.0 - self._offset) * mf).max(axis=0))
            out.append(self.quantile(peak, q))
        return out
