"""The shield's look-ahead peak: the largest fatigue over planned segments, read after every step of h, the same
in the compiled loop as through the unit's own steps, and the unit left as it was."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.peaks import plan_peaks, split
from fatigue_auction.fmus.unit import FatigueUnit

H = 0.1
segments = st.lists(st.tuples(st.sampled_from([0.0, 0.1, 0.3, 0.6]), st.floats(0.0, 40.0)), max_size=4)


def shoulder(fmi: int, warm_s: float = 20.0) -> FatigueUnit:
    """A 3CC-r unit that worked at 0.3 for ``warm_s`` and is now resting (its rest flag set)."""
    unit = FatigueUnit(fmu_path("3ccr", fmi), parameters={"region": "shoulder", "fatigue_offset": 0.2})
    unit.set_load(0.3)
    for _ in range(round(warm_s / H)):
        unit.step(H)
    unit.set_load(0.0, rest=True)
    unit.step(H)
    return unit


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fmi=st.sampled_from([2, 3]), plans=st.lists(segments, min_size=1, max_size=5))
def test_the_compiled_peaks_are_the_units_own_steps(fmi, plans):
    with shoulder(fmi) as unit, shoulder(fmi) as twin:
        peaks = plan_peaks(unit, plans, H)
        # By hand: the unit's own look-ahead over the same steps of h, the current value included.
        expected = [
            max([twin.fatigue, *twin.predict_each(split(plan, H))]) if split(plan, H) else twin.fatigue
            for plan in plans
        ]
        assert peaks == expected
        # The unit is left exactly as it was: its next steps are its twin's.
        assert (unit.time, unit.fatigue) == (twin.time, twin.fatigue)
        assert [unit.step(H) for _ in range(30)] == [twin.step(H) for _ in range(30)]


def test_the_peak_is_inside_the_plan_not_at_its_end():
    """Work then rest: the peak is the end of the work, above the plan's end and below the work's asymptote."""
    with shoulder(2) as unit:
        (peak,) = plan_peaks(unit, [[(0.4, 30.0), (0.0, 60.0)]], H)
        after_work, after_rest = unit.predict_each([(0.4, 30.0), (0.0, 60.0)])
        assert peak == pytest.approx(after_work, abs=1e-4) and peak > after_rest + 0.01
        # A plan that only rests peaks now.
        assert plan_peaks(unit, [[(0.0, 30.0)], []], H) == [unit.fatigue, unit.fatigue]


def test_a_segment_is_stepped_at_h_with_its_remainder_last():
    assert split([(0.3, 0.25), (0.0, 0.1)], H) == [(0.3, 0.1), (0.3, 0.1), (0.3, pytest.approx(0.05)), (0.0, 0.1)]
    assert len(split([(0.3, 2.0000001)], H)) == 20  # a remainder within a millionth of a step joins the step


def test_bad_segments_and_steps_are_refused():
    with shoulder(2, warm_s=0.0) as unit:
        with pytest.raises(FatigueFMUError, match=r"load in \[0, 1\].*value = \(1.5, 3.0\)"):
            plan_peaks(unit, [[(1.5, 3.0)]], H)
        with pytest.raises(FatigueFMUError, match="finite duration"):
            plan_peaks(unit, [[(0.2, float("inf"))]], H)
        with pytest.raises(ValueError, match="step must be > 0"):
            plan_peaks(unit, [[(0.2, 1.0)]], 0.0)


@pytest.mark.parametrize(
    "mode, load, pattern",
    [
        (1, 0.8, r"fatigue output is NaN.*variable 'fatigue'.*value = nan"),
        (2, 0.8, r"outside \[0, 1\].*variable 'fatigue'.*value = 1\.5"),
        (3, 0.8, r"fmi2DoStep returned Error.*deliberate failure"),
        (5, 0.2, r"fmi2DoStep returned Error.*after 50 steps"),
    ],
)
def test_a_failing_look_ahead_raises_the_units_own_error_and_restores_it(faulty, mode, load, pattern):
    with FatigueUnit(faulty, parameters={"k": mode}) as unit:
        before = (unit.time, unit.fatigue)
        with pytest.raises(FatigueFMUError, match=pattern) as info:
            plan_peaks(unit, [[(0.0, 0.5)], [(load, 10.0)]], H)
        assert info.value.path == str(faulty)
        assert (unit.time, unit.fatigue) == before
