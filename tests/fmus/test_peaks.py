"""The shield's look-ahead peak: the largest fatigue over planned segments, read after every step of h, the same
in the compiled loop as through the unit's own steps, and the unit left as it was."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.peaks import _stepped, plan_peaks, split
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


def stepped_peak(unit: FatigueUnit, plan, h: float, tail_max_s: float) -> float:
    """By hand, the unit's own steps: each segment stepped at ``h`` (its remainder last), then rest at ``h``
    while the fatigue rises, at most ``tail_max_s``; the largest value seen, the current one included. The
    unit is restored afterwards."""
    snap = unit.snapshot()
    try:
        values = [unit.fatigue]
        for load, dt in split(plan, h):
            unit.set_load(load)
            values.append(unit.step(dt))
        unit.set_load(0.0)
        for _ in range(round(tail_max_s / h)):
            values.append(unit.step(h))
            if not values[-1] > values[-2]:
                break
        return max(values)
    finally:
        unit.restore(snap)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    fmi=st.sampled_from([2, 3]),
    plans=st.lists(segments, min_size=1, max_size=5),
    tail_max_s=st.sampled_from([0.0, 0.5, 600.0]),
)
def test_the_compiled_peaks_are_the_units_own_steps(fmi, plans, tail_max_s):
    with shoulder(fmi) as unit, shoulder(fmi) as twin:
        peaks = plan_peaks(unit, plans, H, tail_max_s)
        # Two other paths: the unit's own steps by hand, and its own look-ahead (the path of units the compiled
        # loop cannot drive), over the same steps of h, the current value included.
        assert peaks == [stepped_peak(twin, plan, H, tail_max_s) for plan in plans]
        tail_steps = round(tail_max_s / H)
        assert peaks == [_stepped(twin, split(plan, H), H, tail_steps)[0] for plan in plans]
        # The unit is left exactly as it was: its next steps are its twin's.
        assert (unit.time, unit.fatigue) == (twin.time, twin.fatigue)
        assert [unit.step(H) for _ in range(30)] == [twin.step(H) for _ in range(30)]


@pytest.mark.parametrize("region, lr, short_by", [("trunk", 1.0, 1e-6), ("trunk", 0.3, 5e-4), ("elbow", 0.3, 4e-4)])
def test_the_rest_after_work_lasts_until_the_fmus_own_peak_has_passed(region, lr, short_by):
    """A slow relaxation (small LR) makes the fatigue rise for seconds after work: the look-ahead follows it to
    its peak, which stepping the unit through a long rest finds too, and which a fixed rest of 1 s misses."""
    with FatigueUnit(fmu_path("3ccr", 2), parameters={"region": region, "fatigue_offset": 0.2, "LR": lr}) as unit:
        plan = [(0.0, 2.0), (0.3, 30.0)]
        (peak,) = plan_peaks(unit, [plan], H, 600.0)
        (fixed,) = plan_peaks(unit, [[*plan, (0.0, 1.0)]], H)  # the former look-ahead: 1 s of rest
        snap = unit.snapshot()
        trace = []
        for load, dt in split(plan, H):
            unit.set_load(load, rest=load <= 0.0)  # as the master sets a human's loads
            trace.append(unit.step(dt))
        unit.set_load(0.0, rest=True)
        trace += [unit.step(H) for _ in range(round(300.0 / H))]
        unit.restore(snap)
        assert peak == pytest.approx(max(trace), abs=1e-12)
        assert peak > trace[len(split(plan, H)) - 1]  # above the end of the work: the rise is real
        assert peak - fixed > short_by


def test_a_rise_longer_than_the_tail_is_an_error():
    with FatigueUnit(fmu_path("3ccr", 2), parameters={"region": "trunk", "fatigue_offset": 0.2, "LR": 0.3}) as unit:
        with pytest.raises(FatigueFMUError, match=r"still rises after 0.5 s of rest.*shield.tail_max_s"):
            plan_peaks(unit, [[(0.3, 30.0)]], H, 0.5)
        with pytest.raises(ValueError, match="finite and >= 0"):
            plan_peaks(unit, [[(0.3, 30.0)]], H, float("inf"))


def test_a_resting_unit_is_looked_ahead_at_work():
    """The master rests a human with the rest flag; a plan's work must still count as work (the look-ahead clears
    the flag): the same state without the flag gives the same peak, well above a plan of rest."""
    with shoulder(2) as flagged, shoulder(2) as plain:
        plain.set_load(0.0, rest=False)
        assert flagged._rest_val is not None and bool(flagged._rest_val[0]) and not plain._rest_val[0]
        work = [[(0.0, 1.0), (0.3, 20.0)]]
        assert plan_peaks(flagged, work, H, 600.0) == plan_peaks(plain, work, H, 600.0)
        assert plan_peaks(flagged, work, H, 600.0)[0] > plan_peaks(flagged, [[(0.0, 21.0)]], H, 600.0)[0] + 0.01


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


def test_a_unit_in_a_child_process_is_looked_ahead_through_its_own_steps_alike():
    """The unit the compiled loop cannot drive (isolated in a child process) steps the same plans, rest after
    them included, through its own look-ahead: the same peaks as the in-process unit's compiled loop."""
    from fatigue_auction.fmus.isolated import IsolatedFatigueUnit

    params = {"region": "trunk", "fatigue_offset": 0.2, "LR": 0.3}
    plans = [[(0.0, 2.0), (0.3, 30.0)], [], [(0.2, 5.05), (0.0, 1.0), (0.4, 3.0)]]
    with (
        FatigueUnit(fmu_path("3ccr", 2), parameters=params) as local,
        IsolatedFatigueUnit(fmu_path("3ccr", 2), parameters=params) as isolated,
    ):
        for unit in (local, isolated):
            unit.set_load(0.3)
            for _ in range(100):
                unit.step(H)
        assert plan_peaks(isolated, plans, H, 600.0) == pytest.approx(plan_peaks(local, plans, H, 600.0), abs=1e-12)
