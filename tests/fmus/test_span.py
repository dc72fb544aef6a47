"""The span stepper: many FMU steps in one compiled call, the same as FatigueUnit.step call after call."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.span import CHUNK, SpanStepper
from fatigue_auction.fmus.unit import FatigueUnit

GREEN_MAX, RED_MIN = 0.25, 0.40


def units(fmi: int, loads: list[list[float]], start: float = 0.2) -> list[list[FatigueUnit]]:
    """Per human, one 3CC-r unit per load (shoulder preset), the loads set."""
    out = []
    for k, human in enumerate(loads):
        group = []
        for i, load in enumerate(human):
            unit = FatigueUnit(
                fmu_path("3ccr", fmi), parameters={"region": "shoulder", "fatigue_offset": start}, name=f"h{k}:{i}"
            )
            unit.set_load(load, rest=load <= 0.0)
            group.append(unit)
        out.append(group)
    return out


def colours(groups) -> list[int]:
    return [0 if f <= GREEN_MAX else (2 if f >= RED_MIN else 1) for f in (max(u.fatigue for u in g) for g in groups)]


def close(groups) -> None:
    for group in groups:
        for unit in group:
            unit.close()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    fmi=st.sampled_from([2, 3]),
    loads=st.lists(st.lists(st.sampled_from([0.0, 0.15, 0.3, 0.6]), min_size=1, max_size=3), min_size=1, max_size=3),
    start=st.sampled_from([0.0, 0.2, 0.245, 0.39]),
    steps=st.integers(1, 700),
)
def test_compiled_spans_step_as_the_units_do(fmi, loads, start, steps):
    compiled, by_hand = units(fmi, loads, start), units(fmi, loads, start)
    try:
        stepper = SpanStepper(compiled, GREEN_MAX, RED_MIN)
        assert stepper.compiled
        before = colours(compiled)
        values = stepper.step(0.1, steps, before)
        # By hand: FatigueUnit.step until the first step after which a human's colour differs.
        expected = []
        for _ in range(steps):
            expected.append([u.step(0.1) for g in by_hand for u in g])
            if colours(by_hand) != before:
                break
        assert values.tolist() == expected
        assert [u.time for g in compiled for u in g] == [u.time for g in by_hand for u in g]
        assert [u.fatigue for g in compiled for u in g] == [u.fatigue for g in by_hand for u in g]
    finally:
        close(compiled)
        close(by_hand)


def test_a_span_longer_than_a_chunk_and_the_python_loop_agree():
    a, b = units(2, [[0.0, 0.05]], start=0.0), units(2, [[0.0, 0.05]], start=0.0)
    try:
        fast, slow = SpanStepper(a, 0.9, 0.95), SpanStepper(b, 0.9, 0.95)  # no colour change ends it
        slow.compiled = False
        x, y = fast.step(0.1, 9000, [0]), slow.step(0.1, 9000, [0])
        assert x.shape == y.shape and len(x) > CHUNK and x.tolist() == y.tolist()
    finally:
        close(a)
        close(b)


@pytest.mark.parametrize(
    "mode, load, pattern",
    [
        (1, 0.8, r"fatigue output is NaN.*variable 'fatigue', t = 0.1 s, value = nan"),
        (2, 0.8, r"outside \[0, 1\].*variable 'fatigue', t = 0.1 s, value = 1\.5"),
        (3, 0.8, r"fmi2DoStep returned Error.*variable 'TL', t = 0 s, value = 0\.8.*deliberate failure"),
        (5, 0.2, r"fmi2DoStep returned Error.*variable 'TL', t = 5 s, value = 0\.2.*after 50 steps"),
    ],
)
def test_a_failing_step_raises_the_units_own_error(faulty, mode, load, pattern):
    for compiled in (True, False):
        with FatigueUnit(faulty, parameters={"k": mode}) as unit:
            unit.set_load(load)
            stepper = SpanStepper([[unit]], GREEN_MAX, RED_MIN)
            stepper.compiled = compiled
            with pytest.raises(FatigueFMUError, match=pattern) as info:
                stepper.step(0.1, 100, [0])
            assert info.value.path == str(faulty)
