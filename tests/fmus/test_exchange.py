"""The project's models as Model Exchange FMUs (the same C sources, integrated by fmpy's solvers) agree with their
Co-Simulation; the Model Exchange unit keeps the unit's rules (snapshots, look-ahead, errors)."""

from __future__ import annotations

import pytest

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.exchange import ExchangeUnit
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.runtime import open_fatigue_unit
from fatigue_auction.fmus.unit import FatigueUnit

# Work, rest, heavier work, with a load that jumps at communication points: 150 s at h = 0.1 s.
LOADS = [0.3] * 600 + [0.0] * 600 + [0.5] * 300
PARAMETERS = {"linear": {}, "3ccr": {"region": "shoulder"}, "ma": {}}
# CVode at the default relative tolerance 1e-8, restarted at every step: measured at most 8.7e-6 (3ccr).
AGREEMENT = 1e-4


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", sorted(PARAMETERS))
def test_model_exchange_follows_co_simulation(model, fmi):
    path = fmu_path(model, fmi)
    with (
        open_fatigue_unit(path, None, PARAMETERS[model], interface="cs") as cs,
        open_fatigue_unit(path, None, PARAMETERS[model], interface="me") as me,
    ):
        assert type(cs) is FatigueUnit and type(me) is ExchangeUnit
        worst = 0.0
        for load in LOADS:
            cs.set_load(load)
            me.set_load(load)
            worst = max(worst, abs(cs.step(0.1) - me.step(0.1)))
        assert worst < AGREEMENT
        assert abs(cs.outputs()["residual_capacity"] - me.outputs()["residual_capacity"]) < AGREEMENT
        assert me.predict([(0.3, 10.0), (0.0, 5.0)]) == pytest.approx(
            cs.predict([(0.3, 10.0), (0.0, 5.0)]), abs=AGREEMENT
        )


def test_tighter_tolerance_agrees_closer():
    path = fmu_path("ma")
    worst = {}
    for tolerance in (1e-6, 1e-10):
        with FatigueUnit(path) as cs, ExchangeUnit(path, tolerance=tolerance) as me:
            cs.set_load(0.4)
            me.set_load(0.4)
            worst[tolerance] = max(abs(cs.step(0.1) - me.step(0.1)) for _ in range(300))
    assert worst[1e-10] < worst[1e-6] / 10


def test_snapshot_restore_and_euler():
    with ExchangeUnit(fmu_path("3ccr"), solver="euler", max_step=0.01) as me, FatigueUnit(fmu_path("3ccr")) as cs:
        me.set_load(0.3)
        cs.set_load(0.3)
        for _ in range(100):
            me.step(0.1)
            cs.step(0.1)
        assert me.fatigue == pytest.approx(cs.fatigue, abs=1e-3)  # first order, 10 ms steps
        snap = me.snapshot()
        ahead = [me.step(0.1) for _ in range(50)]
        me.restore(snap)
        assert [me.step(0.1) for _ in range(50)] == ahead


def test_errors_keep_the_unit_rules():
    with pytest.raises(ValueError, match="solver must be one of cvode, euler"):
        ExchangeUnit(fmu_path("linear"), solver="rk45")
    with ExchangeUnit(fmu_path("linear")) as me, pytest.raises(FatigueFMUError, match="load outside"):
        me.set_load(2.0)
