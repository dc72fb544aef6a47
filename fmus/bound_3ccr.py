"""A certified upper bound of the 3CC-r model's fatigue over a bundle of tasks, in closed form.

The fatigue shield admits a bid only if the operator's fatigue stays at or below ``threshold - margin`` at every
instant of the bundle. For the project's 3CC-r FMU (``fmus/3ccr``) that can be proven rather than simulated:
this module gives, from the FMU's current state (its ``MF`` and ``MA`` outputs) and parameters (its calculated
parameters ``F_effective``, ``R_effective``, ``r_effective`` and ``LR``, ``fatigue_offset``,
``rest_threshold``: read from the FMU, so the preset table in ``model.c`` stays the one source of the
numbers), an upper bound of the ``fatigue`` output at the end of a bundle and over all of it. Plain floats and
numpy; no FMU is needed to evaluate a bound.

The model (``fmus/3ccr/readme.md``), with TL constant over a segment:
    MA' = C - F*MA,   MF' = F*MA - a*MF,   C = LD*min(TL - MA, MR) if MA < TL, C = LR*(TL - MA) if MA >= TL,
where a = R at work and a = r*R at rest (TL <= rest_threshold, the model then uses TL = 0: walking is rest).

Derivation. Let k = LR + F and D = max(MA0 - TL, 0).
1. MA(t) <= TL + D*exp(-k t). Above the target the controller is linear: where MA >= TL,
   MA' = LR*(TL - MA) - F*MA <= -k*(MA - TL) - F*TL <= -k*(MA - TL), so the excess z = max(MA - TL, 0) obeys
   z <= D exp(-k t). Below the target C <= LD*(TL - MA) and C -> 0 as MA -> TL, so at MA = TL the field is
   MA' = -F*TL <= 0: MA never crosses TL upward (MA0 <= TL keeps MA <= TL; MA0 > TL decays to TL and stays).
   At rest (TL = 0) this is exact: MA = MA0 exp(-k t).
2. Comparison: with u(t) = TL + D exp(-k t) >= MA(t), the bound y solves y' = F*u - a*y, y(0) = MF0; then
   (y - MF)' = F*(u - MA) - a*(y - MF) >= -a*(y - MF), so (y - MF)*exp(a t) never decreases: y >= MF.
   Solved: y(t) = c + (MF0 - c) e^{-a t} + F*D*(e^{-a t} - e^{-k t})/(k - a), c = F*TL/a. With D = 0 this is
   the fast-controller limit MF0 e^{-R t} + (F TL/R)(1 - e^{-R t}) at work and MF0 e^{-rR t} at rest. It holds
   for any LD > 0 (LD does not enter it); at work it is the exact solution when LD, LR -> infinity with
   MA0 = TL (its gap to the model shrinks like F*TL/LD), at rest it is exact for any LR (u = MA there).
3. Peak within a segment: y = c + A e^{-a t} + B e^{-k t} (A = MF0 - c + F D/(k - a), B = -F D/(k - a)), so
   y' = e^{-a t} (-a A + k F D/(k - a) e^{-(k - a) t}): the bracket is monotone in t, y' changes sign at most
   once, and the maximum over [0, d] is at 0, at d or at the one root t* (in closed form). With D = 0 the bound
   is monotone toward its asymptote c and the peak is an end. D > 0 is the muscle relaxing after work: its
   active units still fatigue for a fraction of a second, so MF creeps up by at most F*D/(k - a) before
   falling (about 5e-4 after work at TL 0.3 with LR = 10).
4. Chaining: y is increasing in MF0 and in MA0, so bounds of the state at a segment's end (y(d) for MF,
   min(1, TL + D e^{-k d}) for MA) are valid starting values for the next; the bundle's peak is the largest
   segment peak. ``then_rest`` (default) adds the rest after the bundle (the relaxation above), so that the
   admitted fatigue also holds until the next decision.
5. The ``fatigue`` output is fatigue_offset + (1 - fatigue_offset)*MF, increasing in MF: it maps the bound. A
   human's scalar fatigue is the largest over body regions, so the human's bound is the largest regional bound,
   each region chained over its own loads (zero, i.e. rest, where a task does not load it).
If k <= a (only with absurd custom parameters) the bound falls back to MA <= max(MA0, TL), which is monotone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "BundleBound",
    "Params3CCR",
    "SegmentBound",
    "State3CCR",
    "bundle_bound",
    "bundle_peak",
    "fatigue_of",
    "human_bound",
    "mf_bound",
    "parameters_of",
    "segment_bound",
    "state_of",
]

# The FMU variables the bound reads (fmus/3ccr/FMI2.xml): the values in use after the preset and rate_scale.
PARAMETER_VARIABLES = ("F_effective", "R_effective", "r_effective", "LR", "fatigue_offset", "rest_threshold")
ALL_REGIONS = "all"  # as in twin/human.py: a single unit that receives the largest load of a task


@dataclass(frozen=True)
class Params3CCR:
    """The 3CC-r parameters the bound needs (1/s, except ``r``, ``fatigue_offset`` and ``rest_threshold``); build
    it with :func:`parameters_of` from the FMU. ``LR`` may be ``math.inf`` (the fast-controller limit)."""

    F: float
    R: float
    r: float
    LR: float
    fatigue_offset: float = 0.0
    rest_threshold: float = 0.0

    def __post_init__(self) -> None:
        if not (self.F > 0 and self.R > 0 and self.r >= 1 and self.LR > 0 and 0 <= self.fatigue_offset < 1):
            raise ValueError(f"3CC-r parameters out of range: {self}")


class State3CCR(NamedTuple):
    """A region's state, or upper bounds of it: fatigued (MF) and active (MA) fractions, MA + MF <= 1."""

    MF: float
    MA: float


class SegmentBound(NamedTuple):
    """Upper bounds over one segment: of MF at its end and over all of it (``peak``), and of MA at its end."""

    end: float
    peak: float
    ma_end: float


class BundleBound(NamedTuple):
    """Upper bounds of the ``fatigue`` output at the end of a bundle and over all of it, and of the state at its
    end (before any ``then_rest``)."""

    end: float
    peak: float
    state: State3CCR


def parameters_of(unit: Any) -> Params3CCR:
    """The parameters a 3CC-r unit runs with, read from the FMU (a :class:`~fatigue_auction.fmus.unit.FatigueUnit`
    or anything with its ``values(names)``)."""
    v = unit.values(PARAMETER_VARIABLES)
    return Params3CCR(
        v["F_effective"], v["R_effective"], v["r_effective"], v["LR"], v["fatigue_offset"], v["rest_threshold"]
    )


def state_of(unit: Any) -> State3CCR:
    """A 3CC-r unit's current state from its ``MF`` and ``MA`` outputs."""
    out = unit.outputs()
    return State3CCR(out["MF"], out["MA"])


def fatigue_of(mf: float, params: Params3CCR) -> float:
    """The FMU's ``fatigue`` output for a given MF (increasing in MF, so it maps upper bounds to upper bounds)."""
    return params.fatigue_offset + (1.0 - params.fatigue_offset) * mf


def _rates(ma0: float, load: float, params: Params3CCR) -> tuple[float, float, float, float]:
    """(target load in the model, recovery rate a, relaxation rate k, excess D) of a segment."""
    rest = load <= params.rest_threshold
    tl = 0.0 if rest else float(load)
    a = params.R * (params.r if rest else 1.0)
    return tl, a, params.LR + params.F, max(ma0 - tl, 0.0)


def mf_bound(mf0: float, ma0: float, load: float, t: Any, params: Params3CCR) -> Any:
    """The bound y(t) of MF at times ``t`` (seconds from the start, a float or an array) into a segment of
    constant ``load`` that starts from MF <= ``mf0`` and MA <= ``ma0`` (see the module's derivation)."""
    tl, a, k, d_excess = _rates(ma0, load, params)
    t = np.asarray(t, dtype=float)
    if k <= a * (1.0 + 1e-9):  # the fallback: MA <= max(MA0, TL)
        c = params.F * max(ma0, tl) / a
        return np.minimum(1.0, c + (mf0 - c) * np.exp(-a * t))
    c = params.F * tl / a
    y = c + (mf0 - c) * np.exp(-a * t)
    if d_excess > 0.0 and math.isfinite(k):
        # (e^{-at} - e^{-kt})/(k - a), written without cancellation
        y = y + params.F * d_excess * np.exp(-a * t) * -np.expm1(-(k - a) * t) / (k - a)
    return np.minimum(1.0, y)


def segment_bound(mf0: float, ma0: float, load: float, duration: float, params: Params3CCR) -> SegmentBound:
    """Upper bounds of MF at the end of a segment of constant ``load`` (fraction of MVC; at or below
    ``rest_threshold`` it is rest) lasting ``duration`` seconds (``math.inf`` allowed) and over all of it, and of
    MA at its end, given MF <= ``mf0`` and MA <= ``ma0`` at its start."""
    if not (duration >= 0.0 and 0.0 <= load <= 1.0):
        raise ValueError(f"segment needs a load in [0, 1] and a duration >= 0, got ({load}, {duration})")
    tl, a, k, d_excess = _rates(ma0, load, params)

    def y(t: float) -> float:
        return float(mf_bound(mf0, ma0, load, t, params))

    end = y(duration)
    if k <= a * (1.0 + 1e-9):
        return SegmentBound(end, max(mf0, end), min(1.0, max(ma0, tl)))
    ma_end = min(1.0, tl + (d_excess * math.exp(-k * duration) if math.isfinite(k) else 0.0))
    peak = max(y(0.0), end)
    if d_excess > 0.0 and math.isfinite(k):
        # y' = e^{-at} (-a A + k F D/(k - a) e^{-(k - a) t}), A = mf0 - c + F D/(k - a): one root at most.
        g = params.F * d_excess / (k - a)
        big_a = mf0 - params.F * tl / a + g
        # A <= 0 (or so small that a A underflows): y increases throughout
        ratio = k * g / (a * big_a) if a * big_a > 0.0 else math.inf
        if 1.0 < ratio < math.inf:  # y' > 0 at t = 0 and a root inside: y rises to t*, then falls
            t_star = math.log(ratio) / (k - a)
            if t_star < duration:
                peak = max(peak, y(t_star))
    return SegmentBound(end, min(1.0, peak), ma_end)


def bundle_bound(
    state: State3CCR | tuple[float, float],
    segments: Sequence[tuple[float, float]],
    params: Params3CCR,
    *,
    then_rest: bool = True,
) -> BundleBound:
    """Upper bounds of the ``fatigue`` output over the (load, duration) ``segments`` from ``state`` (MF, MA):
    at the end and at the peak; ``then_rest`` extends the peak over the rest that follows the bundle."""
    mf, ma = state
    if not (-1e-9 <= mf <= 1.0 + 1e-9 and -1e-9 <= ma <= 1.0 + 1e-9):  # NaN fails too
        raise ValueError(f"state (MF, MA) = ({mf}, {ma}) outside [0, 1]")
    # rounding of an FMU's state: raising a lower end to 0 keeps an upper bound, and MF, MA never exceed 1
    mf, ma = min(1.0, max(0.0, mf)), min(1.0, max(0.0, ma))
    peak = mf
    for load, duration in segments:
        seg = segment_bound(mf, ma, load, duration, params)
        peak = max(peak, seg.peak)
        mf, ma = seg.end, seg.ma_end
    end_state = State3CCR(mf, ma)
    if then_rest:
        peak = max(peak, segment_bound(mf, ma, 0.0, math.inf, params).peak)
    return BundleBound(fatigue_of(mf, params), fatigue_of(peak, params), end_state)


def bundle_peak(
    state: State3CCR | tuple[float, float],
    segments: Sequence[tuple[float, float]],
    params: Params3CCR,
    *,
    then_rest: bool = True,
) -> float:
    """The upper bound of the ``fatigue`` output over the whole bundle (see :func:`bundle_bound`)."""
    return bundle_bound(state, segments, params, then_rest=then_rest).peak


def human_bound(
    states: Mapping[str, State3CCR | tuple[float, float]],
    params: Mapping[str, Params3CCR],
    tasks: Sequence[tuple[float, Mapping[str, float], float]],
    *,
    then_rest: bool = True,
) -> BundleBound:
    """Upper bounds of a human's scalar fatigue (the largest region output) over planned ``tasks`` of (walk
    seconds, loads per region, work seconds), as ``twin.human.HumanFatigue.predict`` takes them: each region
    rests while walking and wherever a task does not load it. ``states`` and ``params`` are per region (read
    with :func:`state_of` and :func:`parameters_of`); the returned ``state`` is the most fatigued region's."""
    single = list(states) == [ALL_REGIONS]
    unknown = set() if single else {r for _, loads, _ in tasks for r in loads} - set(states)
    if unknown:
        raise KeyError(f"task loads regions without a fatigue model: {', '.join(sorted(unknown))}")
    best: BundleBound | None = None
    for region, state in states.items():
        segments = []
        for walk, loads, work in tasks:
            load = max(loads.values(), default=0.0) if single else float(loads.get(region, 0.0))
            segments += [(0.0, walk), (load, work)]
        b = bundle_bound(state, segments, params[region], then_rest=then_rest)
        best = (
            b
            if best is None
            else BundleBound(max(best.end, b.end), max(best.peak, b.peak), b.state if b.end > best.end else best.state)
        )
    if best is None:
        raise ValueError("a human needs at least one fatigue region")
    return best
