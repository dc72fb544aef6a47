"""The fatigue unit: state save/restore, look-ahead, errors that name the FMU, variable, time and value."""

from __future__ import annotations

import logging
import re
import shutil
from pathlib import Path

import pytest
from fmpy import read_model_description

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.checks import parse_fmu_map
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.unit import FatigueUnit

LOADS = [0.0, 0.25, 0.6, 0.1, 0.4, 0.0, 0.9]


def trajectory(unit: FatigueUnit, steps: int, look=None) -> list[float]:
    out = []
    for i in range(steps):
        unit.set_load(LOADS[(i // 13) % len(LOADS)])
        if look:
            look(unit, i)
        out.append(unit.step(0.1))
    return out


@pytest.mark.parametrize("fmi", [2, 3])
def test_snapshot_restore_is_bit_identical(fmi):
    params = {"region": "shoulder", "MF_start": 0.1}
    with FatigueUnit(fmu_path("3ccr", fmi), parameters=params) as plain:
        reference = trajectory(plain, 400)
        reference_outputs = plain.outputs()

    def look_ahead(unit, i):
        if i % 7 == 0:
            snap = unit.snapshot()
            unit.set_load(0.8)
            for _ in range(25):
                unit.step(0.1)
            unit.restore(snap)
            unit.release(snap)
        unit.predict([(0.3, 10.0), (0.0, 4.5), (0.7, 12.0)])

    with FatigueUnit(fmu_path("3ccr", fmi), parameters=params) as looked:
        assert trajectory(looked, 400, look_ahead) == reference
        assert looked.outputs() == reference_outputs
        assert looked.time == pytest.approx(40.0)


@pytest.mark.parametrize("fmi", [2, 3])
def test_predict_equals_stepping_ahead(fmi):
    with FatigueUnit(fmu_path("3ccr", fmi), parameters={"region": "elbow"}) as unit:
        unit.set_load(0.2)
        unit.step(30.0)
        bundle = [(0.3, 10.0), (0.15, 8.0), (0.5, 12.0)]
        predicted = unit.predict(bundle)
        assert unit.time == 30.0
        for tl, d in bundle:
            unit.set_load(tl)
            unit.step(d)
        assert unit.fatigue == predicted
        assert predicted > 0.0


def test_restore_rewinds_time_and_load():
    with FatigueUnit(fmu_path("linear")) as unit:
        unit.set_load(0.3)
        unit.step(10.0)
        snap = unit.snapshot()
        unit.set_load(0.0, rest=True)
        unit.step(10.0)
        unit.restore(snap)
        assert (unit.time, unit.fatigue) == (10.0, pytest.approx(0.25))
        unit.step(10.0)  # the snapshot's load (0.3, working) is back in force
        assert unit.fatigue == pytest.approx(0.30)


def test_rest_flag_stops_linear_fatigue():
    with FatigueUnit(fmu_path("linear")) as unit:
        unit.set_load(0.4, rest=True)
        unit.step(20.0)
        assert unit.fatigue == 0.2
        unit.set_load(0.4)
        unit.step(20.0)
        assert unit.fatigue == pytest.approx(0.3)


def test_extrapolation_when_fmu_cannot_save_state(tmp_path, caplog, craft):
    path = craft(
        "nostate.fmu",
        fmu_path("linear"),
        edit_xml=lambda x: x.replace('canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"'),
    )
    with FatigueUnit(path) as unit:
        assert not unit.can_save_state
        with pytest.raises(FatigueFMUError, match="cannot save its state"):
            unit.snapshot()
        with caplog.at_level(logging.WARNING, logger="fatigue_auction.fmus.unit"):
            assert unit.predict([(0.3, 10.0)]) == 0.2  # nothing observed yet
            unit.set_load(0.3)
            for _ in range(100):
                unit.step(0.1)
            # linear: the observed rate per unit load is k / 0.3, so the extrapolation is exact here
            assert unit.predict([(0.3, 20.0), (0.0, 5.0)]) == pytest.approx(unit.fatigue + 20 * 5e-3, abs=1e-12)
        warnings = [r for r in caplog.records if "extrapolate" in r.getMessage()]
        assert len(warnings) == 1 and str(path) in warnings[0].getMessage()


@pytest.mark.parametrize(
    "mode, pattern",
    [
        (1, r"fatigue output is NaN.*variable 'fatigue', t = 1.1 s, value = nan"),
        (2, r"outside \[0, 1\].*variable 'fatigue', t = 1.1 s, value = 1\.5"),
        (3, r"fmi2DoStep returned Error.*variable 'TL', t = 1 s, value = 0\.8.*deliberate failure"),
    ],
)
def test_runtime_errors_name_fmu_variable_time_value(faulty, mode, pattern):
    with FatigueUnit(faulty, parameters={"k": mode}) as unit:
        unit.set_load(0.3)
        for _ in range(10):
            unit.step(0.1)
        unit.set_load(0.8)
        with pytest.raises(FatigueFMUError, match=pattern) as info:
            unit.step(0.1)
        assert str(faulty) in str(info.value)
        assert info.value.path == str(faulty)


def test_bad_inputs_and_parameters():
    path = fmu_path("3ccr")
    with pytest.raises(FatigueFMUError, match=r"no settable parameter\(s\) 'G'.*variable 'G'"):
        FatigueUnit(path, parameters={"G": 1.0})
    with pytest.raises(FatigueFMUError, match=r"items: custom, shoulder, elbow"):
        FatigueUnit(path, parameters={"region": "neck"})
    with pytest.raises(FatigueFMUError, match=r"F = -1 is outside"):
        FatigueUnit(path, parameters={"region": "custom", "F": -1.0})
    with pytest.raises(FatigueFMUError, match=r"r must be >= 1"):
        FatigueUnit(path, parameters={"region": "custom", "r": 0.5})
    with FatigueUnit(path) as unit:
        with pytest.raises(FatigueFMUError, match=r"load outside \[0, 1\].*'TL'.*value = 1\.2"):
            unit.set_load(1.2)
        with pytest.raises(FatigueFMUError, match=r"load outside"):
            unit.set_load(float("nan"))
        with pytest.raises(FatigueFMUError, match=r"duration >= 0"):
            unit.predict([(0.3, -1.0)])


@pytest.mark.parametrize("model", ["linear", "3ccr", "ma"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_model_description_matches_the_c_table(model, fmi):
    """Start values in the XML equal what the FMU reports before a step: catches value references that
    drifted between the hand-written model descriptions and config.h."""
    path = fmu_path(model, fmi)
    md = read_model_description(str(path))
    with FatigueUnit(path) as unit:
        fmu = unit._fmu
        for v in md.modelVariables:
            if v.start is None or v.causality == "independent":
                continue
            if v.type in ("Real", "Float64"):
                got = (fmu.getReal if fmi == 2 else fmu.getFloat64)([v.valueReference])[0]
                assert got == pytest.approx(float(v.start), rel=1e-15), v.name
            elif v.type == "Boolean":
                assert fmu.getBoolean([v.valueReference])[0] == (v.start in (True, "true")), v.name
            else:
                got = (fmu.getInteger if fmi == 2 else fmu.getInt64)([v.valueReference])[0]
                assert got == int(v.start), v.name
        outputs = unit.outputs()
        assert set(outputs) == {v.name for v in md.modelVariables if v.causality == "output"}


def test_outputs_and_context_manager_close():
    unit = FatigueUnit(fmu_path("ma"), name="shoulder-op1")
    with unit:
        unit.set_load(0.5)
        unit.step(10.0)
        out = unit.outputs()
        assert out["residual_capacity"] == pytest.approx(1 - out["fatigue"])
    assert unit._fmu is None
    unit.close()  # idempotent


def test_checked_extraction_is_shared_until_the_file_changes(tmp_path):
    copy = tmp_path / "ma.fmu"
    shutil.copyfile(fmu_path("ma"), copy)
    with FatigueUnit(copy) as a, FatigueUnit(copy) as b:
        assert a._checked is b._checked  # one check and extraction for every unit of the same file
        a.set_load(0.5)
        a.step(10.0)
        b.step(10.0)
        assert a.fatigue > b.fatigue == 0.0  # one extraction, two independent instances
    shutil.copyfile(fmu_path("linear"), copy)  # the same path, new content: checked and extracted again
    with FatigueUnit(copy) as c:
        assert c._checked is not a._checked
        assert c._checked.unzipdir != a._checked.unzipdir
        assert c._checked.model_description.modelName != a._checked.model_description.modelName


def _extraction_folder_of_a_unit(path: str) -> str:
    with FatigueUnit(path) as unit:
        return str(unit._checked.unzipdir.parent)


def test_a_pool_worker_removes_its_extractions_when_it_ends():
    # Pool workers end through os._exit, past atexit: the folder must go with multiprocessing's finalizers.
    import concurrent.futures
    import multiprocessing

    ctx = multiprocessing.get_context(
        "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    )
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        folder = Path(pool.submit(_extraction_folder_of_a_unit, str(fmu_path("ma"))).result())
        assert folder.is_dir()
    assert not folder.exists()


def test_parse_fmu_map():
    m = parse_fmu_map("load=u, fatigue=y,rest=idle")
    assert (m.load, m.fatigue, m.rest) == ("u", "y", "idle")
    assert parse_fmu_map("fatigue=y,load=u").rest is None
    for bad, msg in [
        ("load=u", "missing fatigue"),
        ("load=u,fatigue=y,speed=v", "unknown role 'speed'"),
        ("load=u,load=v,fatigue=y", "given twice"),
        ("load,fatigue=y", "not ROLE=VARIABLE"),
    ]:
        with pytest.raises(ValueError, match=re.escape(msg)):
            parse_fmu_map(bad)
