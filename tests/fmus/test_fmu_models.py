"""Known answers of the three fatigue models, through fmpy on the built FMUs (fmus/<model>/readme.md)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.unit import FatigueUnit

SHOULDER = {"F": 0.01820, "R": 0.00168, "r": 15.0}
PRESETS = ("shoulder", "elbow", "grip", "trunk", "knee", "ankle", "general")


def closed_form_et(tl: float, F: float, R: float) -> float:
    return -math.log(1.0 - R * (1.0 - tl) / (F * tl)) / R


def endurance(unit: FatigueUnit, tl: float, h: float = 0.1, limit: float = 1e4) -> float:
    unit.set_load(tl)
    while unit.time < limit:
        unit.step(h)
        if unit.outputs()["failure"]:
            return unit.time
    return math.inf


# --- 3CC-r ------------------------------------------------------------------------------------------------


@pytest.fixture
def shoulder():
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "shoulder"}) as unit:
        yield unit


@pytest.mark.parametrize("tl, expected", [(0.30, 144.4), (0.50, 57.6)])
def test_3ccr_shoulder_endurance_time(shoulder, tl, expected):
    assert closed_form_et(tl, SHOULDER["F"], SHOULDER["R"]) == pytest.approx(expected, abs=0.05)
    assert endurance(shoulder, tl) == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("tl, expected", [(0.30, 271.5), (0.50, 108.3)])
def test_3ccr_general_endurance_time(tl, expected):
    assert closed_form_et(tl, 0.00970, 0.00091) == pytest.approx(expected, abs=0.05)
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "general"}) as unit:
        assert endurance(unit, tl) == pytest.approx(expected, rel=0.01)


def test_3ccr_endurance_output_is_closed_form_when_fresh(shoulder):
    shoulder.set_load(0.3)
    shoulder.step(1e-9)  # outputs follow the new load; the state is still fresh to 1e-10
    assert shoulder.outputs()["endurance_time_remaining"] == pytest.approx(144.382, abs=1e-3)


def test_3ccr_no_failure_below_asymptote(shoulder):
    shoulder.set_load(0.08)
    for _ in range(100):
        shoulder.step(60.0)
        assert shoulder.outputs()["failure"] == 0.0
    # MF tends to F*TL/R
    assert shoulder.outputs()["MF"] == pytest.approx(SHOULDER["F"] * 0.08 / SHOULDER["R"], abs=2e-3)


def test_3ccr_sustained_overload_limit(shoulder):
    shoulder.set_load(1.0)
    for _ in range(60):
        shoulder.step(100.0)
    assert shoulder.outputs()["MF"] == pytest.approx(SHOULDER["F"] / (SHOULDER["F"] + SHOULDER["R"]), abs=5e-4)
    assert round(shoulder.outputs()["MF"], 3) == 0.915


def test_3ccr_rest_half_life():
    half_life = math.log(2) / (SHOULDER["r"] * SHOULDER["R"])
    assert half_life == pytest.approx(27.5, abs=0.01)
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "shoulder", "MF_start": 0.4}) as unit:
        unit.set_load(0.0)
        unit.step(half_life)
        assert unit.outputs()["MF"] == pytest.approx(0.2, rel=1e-9)


def test_3ccr_one_task_from_mf_02():
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "shoulder", "MF_start": 0.2}) as unit:
        unit.set_load(0.3)
        for _ in range(100):
            unit.step(0.1)
        assert round(unit.outputs()["MF"], 4) == 0.2502


def test_3ccr_region_presets_and_custom():
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "grip"}) as unit:
        assert (unit._fmu.getReal([19, 20, 21])) == [0.0098, 0.00064, 30.0]
    custom = {"region": "custom", "F": 0.02, "R": 0.002, "r": 10.0}
    with FatigueUnit(fmu_path("3ccr"), parameters=custom) as unit:
        assert unit._fmu.getReal([19, 20, 21]) == [0.02, 0.002, 10.0]


def test_3ccr_fatigue_offset():
    with FatigueUnit(fmu_path("3ccr"), parameters={"fatigue_offset": 0.2}) as unit:
        assert unit.fatigue == 0.2
        unit.set_load(0.3)
        unit.step(30.0)
        out = unit.outputs()
        assert out["fatigue"] == pytest.approx(0.2 + 0.8 * out["MF"], abs=1e-15)


segments = st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 40)), min_size=1, max_size=8)


@pytest.mark.parametrize("h", [0.01, 0.1, 1.0])
@pytest.mark.parametrize("region", PRESETS)
@settings(max_examples=8, deadline=None)
@given(plan=segments)
def test_3ccr_invariants(region, h, plan):
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": region}) as unit:
        for tl, tenths in plan:
            unit.set_load(tl)
            for _ in range(max(1, round(tenths * 0.1 / h))):
                unit.step(h)
            out = unit.outputs()
            assert abs(out["MA"] + out["MR"] + out["MF"] - 1.0) <= 1e-12
            for name in ("MA", "MR", "MF"):
                assert 0.0 <= out[name] <= 1.0, (name, out[name])


@settings(max_examples=15, deadline=None)
@given(plan=segments, region=st.sampled_from(PRESETS))
def test_3ccr_100ms_and_10ms_agree(plan, region):
    coarse = FatigueUnit(fmu_path("3ccr"), parameters={"region": region})
    fine = FatigueUnit(fmu_path("3ccr"), parameters={"region": region})
    with coarse, fine:
        for tl, tenths in plan:
            coarse.set_load(tl)
            fine.set_load(tl)
            for _ in range(tenths):
                coarse.step(0.1)
                for _ in range(10):
                    fine.step(0.01)
            assert abs(coarse.outputs()["MF"] - fine.outputs()["MF"]) <= 1e-4
            assert abs(coarse.fatigue - fine.fatigue) <= 1e-4


# --- linear -----------------------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None)
@given(
    plan=st.lists(
        st.tuples(st.sampled_from([0.0, 0.1, 0.3, 0.9]), st.booleans(), st.integers(1, 300)), min_size=1, max_size=10
    ),
    fmi=st.sampled_from([2, 3]),
)
def test_linear_is_exact(plan, fmi):
    with FatigueUnit(fmu_path("linear", fmi)) as unit:
        assert unit.fatigue == 0.2
        worked = 0.0
        for tl, rest, steps in plan:
            unit.set_load(tl, rest)
            for _ in range(steps):
                unit.step(0.1)
                if tl > 0 and not rest:
                    worked += 0.1
            out = unit.outputs()
            assert out["working_time"] == pytest.approx(worked, abs=1e-9)
            assert out["fatigue"] == min(1.0, 0.2 + 5e-3 * out["working_time"])


def test_linear_saturates_and_fails():
    with FatigueUnit(fmu_path("linear")) as unit:
        unit.set_load(0.5)
        unit.step(100.0)  # f = 0.7: residual 0.3 < 0.5
        assert unit.fatigue == pytest.approx(0.7)
        assert unit.outputs()["failure"] == 1.0
        unit.step(1000.0)
        assert unit.fatigue == 1.0


# --- Ma et al. --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("x", [0.3, 0.5, 0.8])
def test_ma_maximum_endurance_time(x):
    k = 1.0 / 60.0
    met = -math.log(x) / (k * x)
    if x == 0.5:
        assert met == pytest.approx(83.2, abs=0.05)
    with FatigueUnit(fmu_path("ma")) as unit:
        unit.set_load(x)
        unit.step(1e-12)
        assert unit.outputs()["endurance_time_remaining"] == pytest.approx(met, rel=1e-9)
        assert endurance(unit, x, h=0.01) == pytest.approx(met, abs=0.011)


def test_ma_recovery_is_exponential():
    with FatigueUnit(fmu_path("ma"), parameters={"fatigue_start": 0.4, "R_recovery": 0.02}) as unit:
        unit.set_load(0.0)
        for _ in range(300):
            unit.step(0.1)
        assert unit.fatigue == pytest.approx(0.4 * math.exp(-0.02 * 30.0), rel=1e-12)


def test_ma_fatigue_offset():
    with FatigueUnit(fmu_path("ma"), parameters={"fatigue_offset": 0.2}) as unit:
        assert unit.fatigue == 0.2
        unit.set_load(0.5)
        unit.step(30.0)
        out = unit.outputs()
        assert out["fatigue"] == pytest.approx(0.2 + 0.8 * (1.0 - out["residual_capacity"]), abs=1e-15)
        assert out["residual_capacity"] == pytest.approx(math.exp(-0.5 * 30.0 / 60.0), rel=1e-12)


# --- FMI 2 and FMI 3 builds agree ------------------------------------------------------------------------


@pytest.mark.parametrize("model, params", [("linear", {}), ("3ccr", {"region": "knee"}), ("ma", {})])
def test_fmi2_and_fmi3_trajectories_identical(model, params):
    loads = [0.0, 0.2, 0.45, 0.1, 0.0, 0.7, 0.3]
    with (
        FatigueUnit(fmu_path(model, 2), parameters=params) as a,
        FatigueUnit(fmu_path(model, 3), parameters=params) as b,
    ):
        for i in range(700):
            tl = loads[(i // 37) % len(loads)]
            a.set_load(tl)
            b.set_load(tl)
            assert a.step(0.1) == b.step(0.1)
        assert a.outputs() == b.outputs()


# --- rate_scale: the fatigue rate multiplier of every model (recovery unchanged) --------------------------


@pytest.mark.parametrize("fmi", [2, 3])
def test_linear_rate_scale_is_exact(fmi):
    s = 1.3
    with FatigueUnit(fmu_path("linear", fmi), parameters={"rate_scale": s}) as unit:
        for tl, steps in ((0.3, 250), (0.0, 100), (0.6, 123)):
            unit.set_load(tl)
            for _ in range(steps):
                unit.step(0.1)
            out = unit.outputs()
            assert out["fatigue"] == min(1.0, 0.2 + s * 5e-3 * out["working_time"])
        assert out["working_time"] == pytest.approx(37.3, abs=1e-9)


@pytest.mark.parametrize("s", [0.5, 1.5])
def test_3ccr_rate_scale_steady_state(s):
    """At a low load MF tends to s F TL / R; recovery (R_effective) is untouched."""
    tl = 0.04
    with FatigueUnit(fmu_path("3ccr"), parameters={"region": "shoulder", "rate_scale": s}) as unit:
        assert unit._fmu.getReal([19, 20, 21]) == [s * SHOULDER["F"], SHOULDER["R"], SHOULDER["r"]]
        unit.set_load(tl)
        for _ in range(100):
            unit.step(60.0)
        assert unit.outputs()["MF"] == pytest.approx(s * SHOULDER["F"] * tl / SHOULDER["R"], abs=2e-3)


@pytest.mark.parametrize("s", [0.9, 2.0])
def test_ma_rate_scale_divides_endurance(s):
    x, k = 0.5, 1.0 / 60.0
    met = -math.log(x) / (s * k * x)
    with FatigueUnit(fmu_path("ma"), parameters={"rate_scale": s}) as unit:
        unit.set_load(x)
        unit.step(1e-12)
        assert unit.outputs()["endurance_time_remaining"] == pytest.approx(met, rel=1e-9)
        assert endurance(unit, x, h=0.01) == pytest.approx(met, abs=0.011)


@pytest.mark.parametrize("model", ["linear", "3ccr", "ma"])
def test_rate_scale_must_be_positive(model):
    from fatigue_auction.fmus.interface import FatigueFMUError

    with pytest.raises(FatigueFMUError, match=r"rate_scale must be > 0"):
        FatigueUnit(fmu_path(model), parameters={"rate_scale": 0.0})
