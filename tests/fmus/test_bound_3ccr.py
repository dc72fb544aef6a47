"""The certified 3CC-r fatigue bound (fmus/bound_3ccr.py): it bounds the full model at every instant, from any
consistent state, for every preset, over chained bundles with rests and walks, checked against an independent
stiff integration of the model's equations (scipy) and against the project's own FMU stepped through fmpy; it is
tight in the fast-controller limit; a shield that admits tasks by it keeps the simulated fatigue below the
threshold."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fatigue_auction.fmus.bound_3ccr import (
    Params3CCR,
    State3CCR,
    bundle_bound,
    bundle_peak,
    fatigue_of,
    human_bound,
    mf_bound,
    parameters_of,
    segment_bound,
    state_of,
)
from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.unit import FatigueUnit

PRESETS = ("shoulder", "elbow", "grip", "trunk", "knee", "ankle", "general")
TOL = 1e-9  # rounding of the reference integration and of the FMU's RK4 substeps
H = 0.1  # the co-simulation's communication step


@functools.cache
def preset(region: str, LD: float = 10.0, LR: float = 10.0) -> tuple[Params3CCR, float]:
    """The parameters of a preset as the FMU runs them (the numbers live in fmus/3ccr/model.c only), and LD."""
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": region, "LD": LD, "LR": LR}) as unit:
        return parameters_of(unit), unit.values(["LD"])["LD"]


# --- an independent reference: the equations of reference/fatigue-models.md, integrated by scipy ------------


def reference(state: tuple[float, float], segments, params: Params3CCR, LD: float, dt: float = 0.05):
    """MF of the full 3CC-r model over ``segments`` from ``state`` (MF, MA): per segment, (times from its start,
    MF there) on a grid of ``dt`` plus its ends, from scipy's LSODA (ODEPACK) at tight tolerances (within ~1e-11
    of Radau and DOP853 at 1e-11); each segment restarts the integrator (the input jumps there)."""
    mf, ma = state
    out = []
    for load, duration in segments:
        rest = load <= params.rest_threshold
        tl, rr = (0.0, params.r * params.R) if rest else (load, params.R)

        def rhs(_t, x, tl=tl, rr=rr):
            a, f = x
            mr = 1.0 - a - f
            c = params.LR * (tl - a)  # active at or above the target load: relaxed at LR; below it, recruited
            if a < tl:
                c = LD * (tl - a) if mr > tl - a else LD * mr
            return [c - params.F * a, params.F * a - rr * f]

        def jac(_t, x, tl=tl, rr=rr):
            a, f = x
            if a >= tl:
                return [[-params.LR - params.F, 0.0], [params.F, -rr]]
            return [[-LD - params.F, 0.0 if 1.0 - a - f > tl - a else -LD], [params.F, -rr]]

        grid = np.unique(np.append(np.arange(0.0, duration, dt), duration))
        if duration > 0:
            sol = solve_ivp(
                rhs, (0.0, duration), [ma, mf], method="LSODA", jac=jac, t_eval=grid, rtol=1e-11, atol=1e-13
            )
            assert sol.success
            out.append((sol.t, sol.y[1]))
            ma, mf = sol.y[0, -1], sol.y[1, -1]
        else:
            out.append((grid, np.array([mf])))
    return out


def model_and_bound(state, segments, params: Params3CCR, LD: float, dt: float = 0.05):
    """(MF of the reference, the chained bound) at the same instants, concatenated over the segments."""
    runs = reference(state, segments, params, LD, dt)
    return np.concatenate([mf for _, mf in runs]), bound_curve(state, segments, params, [t for t, _ in runs])


def bound_curve(state, segments, params: Params3CCR, times) -> np.ndarray:
    """The chained bound of MF at ``times`` (per segment, seconds from its start), concatenated."""
    out = []
    mf, ma = state[0], state[1]
    for (load, duration), t in zip(segments, times, strict=True):
        out.append(mf_bound(mf, ma, load, t, params))
        mf, _, ma = segment_bound(mf, ma, load, duration, params)
    return np.concatenate(out)


def durations(longest: float):
    """Seconds: none, or at least a millisecond (a subnormal step would only test the integrator)."""
    return st.one_of(st.just(0.0), st.floats(1e-3, longest))


def bundle(rest_between: bool = True, max_segments: int = 4, max_duration: float = 120.0):
    """1-4 work segments of loads in [0, 1], each followed by a rest (or a walk) when ``rest_between``."""
    duration = durations(max_duration)
    work = st.tuples(st.floats(0.0, 1.0, allow_nan=False), duration)
    pause = st.tuples(st.just(0.0), durations(60.0))
    item = st.tuples(work, pause) if rest_between else st.tuples(work)
    return st.lists(item, min_size=1, max_size=max_segments).map(lambda xs: [s for x in xs for s in x])


@st.composite
def states(draw):
    mf = draw(st.floats(0.0, 0.99, allow_nan=False))
    ma = draw(st.floats(0.0, 1.0 - mf, allow_nan=False))
    return State3CCR(mf, ma)


# --- the bound against the reference integration ---------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    state=states(),
    load=st.floats(0.0, 1.0, allow_nan=False),
    duration=durations(300.0),
    region=st.sampled_from(PRESETS),
)
def test_segment_bound_holds_at_every_step(state, load, duration, region):
    params, LD = preset(region)
    ((times, mf),) = reference(state, [(load, duration)], params, LD)
    y = mf_bound(state.MF, state.MA, load, times, params)
    assert np.all(y >= mf - TOL), float(np.max(mf - y))
    end, peak, _ma_end = segment_bound(state.MF, state.MA, load, duration, params)
    assert end == pytest.approx(y[-1], abs=1e-15)
    assert peak >= max(mf) - TOL and peak >= max(y) - 1e-15


@settings(max_examples=120, deadline=None)
@given(state=states(), segments=bundle(), region=st.sampled_from(PRESETS))
def test_bundle_bound_holds_at_every_step(state, segments, region):
    params, LD = preset(region)
    mf, y = model_and_bound(state, segments, params, LD)
    assert np.all(y >= mf - TOL), float(np.max(mf - y))
    b = bundle_bound(state, segments, params, then_rest=False)
    assert b.end >= mf[-1] - TOL and b.peak >= mf.max() - TOL
    fine = bound_curve(state, segments, params, [np.linspace(0.0, d, int(d / 1e-3) + 2) for _, d in segments])
    assert fine.max() - 1e-15 <= b.peak <= fine.max() + 1e-7  # the peak is the curve's largest value (1 ms grid)
    assert bundle_peak(state, segments, params) >= b.peak


@settings(max_examples=60, deadline=None)
@given(
    state=states(),
    segments=bundle(rest_between=False, max_segments=3),
    region=st.sampled_from(PRESETS),
    rest_threshold=st.sampled_from([0.0, 0.05, 0.2]),
    then=durations(30.0),
)
def test_rest_threshold_and_the_rest_after_the_bundle(state, segments, region, rest_threshold, then):
    """Loads at or below rest_threshold are rest for the model (TL = 0, recovery r*R): so for the bound; the
    ``then_rest`` peak covers the relaxation after the bundle."""
    base, LD = preset(region)
    params = Params3CCR(base.F, base.R, base.r, base.LR, 0.0, rest_threshold)
    mf, y = model_and_bound(state, [*segments, (0.0, then)], params, LD)
    assert np.all(y >= mf - TOL)
    assert bundle_peak(state, segments, params) >= mf.max() - TOL


def test_peak_of_a_relaxing_muscle_is_inside_the_segment():
    """After work the active units still fatigue for a moment: MF rises, then falls; the peak is the one root of
    y' (shoulder, rest from MF 0.05, MA 0.3, by hand: t* = ln(k g/(a A))/(k - a) = 0.1459 s, y = 0.050234)."""
    params, LD = preset("shoulder")
    a, k = params.r * params.R, params.LR + params.F
    g = params.F * 0.3 / (k - a)
    t_star = math.log(k * g / (a * (0.05 + g))) / (k - a)
    assert t_star == pytest.approx(0.1459, abs=1e-4)
    end, peak, _ = segment_bound(0.05, 0.3, 0.0, 10.0, params)
    assert peak == pytest.approx(0.050234, abs=1e-6) and peak > 0.05 > end
    ((_, mf),) = reference((0.05, 0.3), [(0.0, 10.0)], params, LD, dt=0.001)
    assert mf.max() > 0.05 and peak >= mf.max()
    assert float(mf_bound(0.05, 0.3, 0.0, t_star, params)) == pytest.approx(peak, abs=1e-15)


# --- known answers and tightness --------------------------------------------------------------------------


def test_hand_computed_value():
    """Shoulder, 10 s at TL 0.3 from MF 0.2 (MA <= 0.3): 0.2 e^{-0.0168} + 3.25 (1 - e^{-0.0168}) = 0.2508120;
    the model (readme) ends at 0.2502."""
    params, _ = preset("shoulder")
    assert pytest.approx(3.25) == params.F * 0.3 / params.R
    end, peak, ma_end = segment_bound(0.2, 0.0, 0.3, 10.0, params)
    assert end == peak == pytest.approx(0.2508120, abs=1e-7)
    assert ma_end == 0.3
    assert segment_bound(0.2, 0.3, 0.3, 10.0, params).end == end  # MA0 <= TL: the same bound
    # rest: exactly MF0 e^{-r R t} when nothing is active; half-life 27.5 s
    assert segment_bound(0.4, 0.0, 0.0, math.log(2) / (params.r * params.R), params).end == pytest.approx(0.2)
    # with the persistent offset 0.2 the fatigue output is 0.2 + 0.8 MF
    offset = Params3CCR(params.F, params.R, params.r, params.LR, fatigue_offset=0.2)
    assert bundle_bound((0.2, 0.0), [(0.3, 10.0)], offset).end == pytest.approx(0.2 + 0.8 * end)


@settings(max_examples=50, deadline=None)
@given(
    mf0=st.floats(0.0, 0.9), load=st.floats(0.01, 1.0), duration=st.floats(0.0, 600.0), region=st.sampled_from(PRESETS)
)
def test_the_bound_is_the_fast_controller_solution_when_ma_starts_at_the_load(mf0, load, duration, region):
    params, _ = preset(region)
    exact = mf0 * math.exp(-params.R * duration) + params.F * load / params.R * -math.expm1(-params.R * duration)
    assert segment_bound(mf0, load, load, duration, params).end == pytest.approx(min(1.0, exact), rel=1e-12)
    fast = Params3CCR(params.F, params.R, params.r, math.inf)
    assert segment_bound(mf0, 1.0, load, duration, fast).end == pytest.approx(min(1.0, exact), rel=1e-12)


@pytest.mark.parametrize("region", ["shoulder", "grip"])
def test_tight_in_the_fast_controller_limit(region):
    """The bound is the fast-controller limit's exact solution: its gap to the full model (scipy and the FMU)
    over work, rest and work again, from MA at the load, shrinks like 1/LD (1.3e-3 at LD = LR = 10/s for the
    shoulder, 1.3e-5 at 1000/s)."""
    segments = [(0.3, 60.0), (0.0, 30.0), (0.3, 60.0)]
    steps = [(load, round(d / H)) for load, d in segments]
    gaps = {}
    for rate in (10.0, 1000.0):
        params, LD = preset(region, rate, rate)
        mf, y = model_and_bound((0.2, 0.3), segments, params, LD, dt=0.1)
        assert np.all(y >= mf - TOL)
        with FatigueUnit(
            fmu_path("3ccr"), parameters={"region": region, "LD": rate, "LR": rate, "MF_start": 0.2}
        ) as unit:
            fmu_steps(unit, [(0.3, 20)])  # MA reaches the load
            state = state_of(unit)
            fatigue = fmu_steps(unit, steps)
        gap = bound_per_step(state, steps, params) - fatigue
        assert np.all(gap >= -TOL)
        gaps[rate] = max(np.max(y - mf), np.max(gap))
    assert gaps[1000.0] < 2e-5 and gaps[10.0] / gaps[1000.0] == pytest.approx(100.0, rel=0.05)


# --- the bound against the project's FMU, stepped by fmpy ---------------------------------------------------


def fmu_steps(unit: FatigueUnit, segments) -> np.ndarray:
    """The FMU's fatigue output at every step of H through ``segments`` of (load, whole steps), loads 0 as rest,
    with the start value first."""
    fs = [unit.fatigue]
    for load, n in segments:
        unit.set_load(load, rest=load <= 0.0)
        fs += [unit.step(H) for _ in range(n)]
    return np.array(fs)


def bound_per_step(state, segments, params: Params3CCR) -> np.ndarray:
    """The chained bound of the fatigue output at the instants :func:`fmu_steps` reports."""
    seconds = [(load, n * H) for load, n in segments]
    times = [np.arange(1, n + 1) * H for _, n in segments]
    curve = bound_curve(state, seconds, params, times)
    return fatigue_of(np.concatenate([[state[0]], curve]), params)


fmu_bundle = st.lists(
    st.tuples(st.tuples(st.floats(0.0, 1.0), st.integers(0, 900)), st.tuples(st.just(0.0), st.integers(0, 300))),
    min_size=1,
    max_size=4,
).map(lambda xs: [s for x in xs for s in x])


@settings(max_examples=30, deadline=None)
@given(
    region=st.sampled_from(PRESETS),
    mf_start=st.floats(0.0, 0.6),
    offset=st.sampled_from([0.0, 0.2]),
    history=st.tuples(st.floats(0.0, 1.0), st.integers(0, 600)),
    segments=fmu_bundle,
    fmi=st.sampled_from([2, 3]),
)
def test_bound_holds_for_the_fmu(region, mf_start, offset, history, segments, fmi):
    """From the FMU's own state (its MF and MA outputs after some history), the bound of its ``fatigue`` output
    holds at every communication step of a bundle, and after each segment of the FMU's own look-ahead
    (``predict_each``: one step per segment, loads 0 sent without the rest flag, as walking is)."""
    with FatigueUnit(
        fmu_path("3ccr", fmi), parameters={"region": region, "MF_start": mf_start, "fatigue_offset": offset}
    ) as unit:
        fmu_steps(unit, [history])
        params, state = parameters_of(unit), state_of(unit)
        assert params.fatigue_offset == offset
        assert fatigue_of(state.MF, params) == pytest.approx(unit.fatigue, abs=1e-15)
        seconds = [(load, n * H) for load, n in segments]
        predicted = unit.predict_each(seconds)
        fatigue = fmu_steps(unit, segments)
    y = bound_per_step(state, segments, params)
    assert np.all(y >= fatigue - TOL), float(np.max(fatigue - y))
    for k, after in enumerate(predicted):
        assert bundle_bound(state, seconds[: k + 1], params).end >= after - TOL
    b = bundle_bound(state, seconds, params)
    assert b.peak >= fatigue.max() - TOL and b.end >= fatigue[-1] - TOL


def test_human_bound_is_the_largest_region_and_walks_rest():
    params = {r: preset(r)[0] for r in ("shoulder", "grip")}
    states = {"shoulder": State3CCR(0.3, 0.2), "grip": State3CCR(0.1, 0.0)}
    tasks = [(3.0, {"shoulder": 0.25}, 20.0), (2.0, {"grip": 0.3, "shoulder": 0.1}, 30.0)]
    b = human_bound(states, params, tasks)
    shoulder = bundle_bound(states["shoulder"], [(0.0, 3.0), (0.25, 20.0), (0.0, 2.0), (0.1, 30.0)], params["shoulder"])
    grip = bundle_bound(states["grip"], [(0.0, 3.0), (0.0, 20.0), (0.0, 2.0), (0.3, 30.0)], params["grip"])
    assert b.peak == max(shoulder.peak, grip.peak) and b.end == max(shoulder.end, grip.end)
    with pytest.raises(KeyError, match="knee"):
        human_bound(states, params, [(0.0, {"knee": 0.2}, 1.0)])


# --- the shield -------------------------------------------------------------------------------------------


def run_shield(seed: int, threshold: float, margin: float, offset: float, tasks: int = 40):
    """Random tasks (walk, loads on shoulder and grip, work) offered one by one to a human of two 3CC-r FMUs
    stepped at 0.1 s: admitted when the chained peak bound is at or below threshold - margin, else the operator
    idles 10 s. Returns (admitted, refused, the largest fatigue seen at any step)."""
    rng = np.random.default_rng(seed)
    units = {
        r: FatigueUnit(fmu_path("3ccr"), parameters={"region": r, "fatigue_offset": offset, "MF_start": 0.02})
        for r in ("shoulder", "grip")
    }
    try:
        params = {r: parameters_of(u) for r, u in units.items()}
        admitted = refused = 0
        worst = max(u.fatigue for u in units.values())
        for _ in range(tasks):
            walk, work = int(rng.integers(0, 40)), int(rng.integers(50, 600))
            loads = {r: float(rng.uniform(0.0, 0.5)) for r in units if rng.random() < 0.7}
            bound = human_bound({r: state_of(u) for r, u in units.items()}, params, [(walk * H, loads, work * H)])
            if bound.peak <= threshold - margin:
                admitted += 1
                plan = [({}, walk), (loads, work)]
            else:
                refused += 1
                plan = [({}, 100)]
            for task_loads, n in plan:
                for r, u in units.items():
                    tl = task_loads.get(r, 0.0)
                    u.set_load(tl, rest=tl <= 0.0)
                for _ in range(n):
                    worst = max(worst, *(u.step(H) for u in units.values()))
        return admitted, refused, worst
    finally:
        for u in units.values():
            u.close()


@settings(max_examples=10, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    threshold=st.sampled_from([0.25, 0.40]),
    margin=st.sampled_from([0.0, 0.02]),
    offset=st.sampled_from([0.0, 0.2]),
)
def test_shield_keeps_the_fmu_below_the_threshold(seed, threshold, margin, offset):
    """The proven bound: the shielded human's fatigue never exceeds threshold - margin (so never the threshold)
    at any step."""
    _, _, worst = run_shield(seed, threshold, margin, offset)
    assert worst <= threshold - margin + TOL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shield_admits_and_refuses(seed):
    """Not vacuous: the shield admits most tasks, refuses some, and lets fatigue come close to the limit."""
    admitted, refused, worst = run_shield(seed, 0.40, 0.02, 0.0)
    assert admitted >= 20 and refused >= 5
    assert 0.33 < worst <= 0.38 + TOL


def test_parameters_and_state_come_from_the_fmu():
    """The bound reads the values the FMU runs with (preset, rate_scale) and its MA, MF outputs."""
    with FatigueUnit(
        fmu_path("3ccr", 3), parameters={"region": "grip", "rate_scale": 2.0, "LR": 20.0, "rest_threshold": 0.05}
    ) as unit:
        grip = preset("grip")[0]
        assert parameters_of(unit) == Params3CCR(2.0 * grip.F, grip.R, grip.r, 20.0, 0.0, 0.05)
        unit.set_load(0.4)
        unit.step(1.0)
        out = unit.outputs()
        assert state_of(unit) == (out["MF"], out["MA"]) and 0.39 < out["MA"] < 0.4
        with pytest.raises(FatigueFMUError, match="no Float variable"):
            unit.values(["region"])
