"""``--isolate-fmu``: same answers as in process; a crashing FMU ends only its own unit."""

from __future__ import annotations

import pytest

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.checks import FMUCheckError
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.isolated import FatigueFMUCrash, IsolatedFatigueUnit
from fatigue_auction.fmus.runtime import open_fatigue_unit
from fatigue_auction.fmus.unit import FatigueUnit


def test_isolated_matches_in_process():
    params = {"region": "shoulder"}
    loads = [0.3, 0.0, 0.5, 0.1]
    with (
        FatigueUnit(fmu_path("3ccr", 3), parameters=params) as local,
        open_fatigue_unit(fmu_path("3ccr", 3), parameters=params, isolate=True) as remote,
    ):
        assert isinstance(remote, IsolatedFatigueUnit)
        assert remote.fmi == 3 and remote.can_save_state
        for i in range(300):
            local.set_load(loads[i // 75])
            remote.set_load(loads[i // 75])
            assert remote.step(0.1) == local.step(0.1)
            if i == 150:
                bundle = [(0.4, 10.0), (0.0, 3.0)]
                assert remote.predict(bundle) == local.predict(bundle)
                snap = remote.snapshot()
                remote.step(5.0)
                remote.restore(snap)
                remote.release(snap)
        assert remote.time == pytest.approx(local.time)
        assert remote.outputs() == local.outputs()


def test_crash_ends_only_that_unit(faulty):
    with IsolatedFatigueUnit(faulty, parameters={"k": 4}) as unit:
        unit.set_load(0.3)
        unit.step(0.1)
        unit.set_load(0.9)
        with pytest.raises(FatigueFMUCrash, match=r"killed by SIGSEGV while stepping.*t = 0\.1 s") as info:
            unit.step(0.1)
        assert str(faulty) in str(info.value)
    # the parent is fine and a fresh unit works
    with IsolatedFatigueUnit(fmu_path("linear")) as unit:
        unit.set_load(0.3)
        assert unit.step(10.0) == pytest.approx(0.25)


def test_errors_cross_the_process_boundary(faulty, tmp_path):
    with IsolatedFatigueUnit(faulty, parameters={"k": 1}) as unit:
        unit.set_load(0.9)
        with pytest.raises(FatigueFMUError, match=r"NaN.*variable 'fatigue'.*value = nan") as info:
            unit.step(0.1)
        assert info.value.variable == "fatigue"
        with pytest.raises(FatigueFMUError, match="load outside"):
            unit.set_load(-0.1)
    with pytest.raises(FMUCheckError, match="fatigue variable 'nope' does not exist"):
        IsolatedFatigueUnit(fmu_path("ma"), {"load": "TL", "fatigue": "nope"})
