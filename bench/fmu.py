"""Per-step cost of the fatigue FMU through the wrapper (FMI 2, FMI 3, isolated) against fmpy's high-level calls.

One step = set the load input + doStep(0.1 s) + read the fatigue output, with the load changing every step so
that the input is really sent. Model: 3ccr, shoulder preset. Each figure is the median of several repeats.
Targets (issue 3): FMI 2 in process <= 10 us, isolated <= 60 us, predict over a 3-task bundle <= 50 us.

    python bench/fmu.py [--steps N] [--repeats R]

The last line printed is one JSON object with the measured keys.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.fmus.isolated import IsolatedFatigueUnit
from fatigue_auction.fmus.models import MODELS
from fatigue_auction.fmus.unit import FatigueUnit

REGION_PARAMETER = MODELS["3ccr"].region_parameter
PARAMS = {REGION_PARAMETER: "shoulder"}
H = 0.1
BUNDLE = [(0.15, 10.0), (0.25, 9.0), (0.10, 11.0)]  # three ~10 s tasks
TARGETS = {"step_us_fmi2": 10.0, "step_us_isolated": 60.0, "predict_bundle_us": 50.0}


def per_call_us(run: Callable[[int], None], n: int, repeats: int) -> list[float]:
    run(min(n, 1000))  # warm-up
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(n)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return out


def wrapper_steps(unit) -> Callable[[int], None]:
    def run(n: int) -> None:
        for i in range(n):
            unit.set_load(0.3 if i & 1 else 0.2)
            unit.step(H)
            _ = unit.fatigue

    return run


def wrapper_predict(unit) -> Callable[[int], None]:
    def run(n: int) -> None:
        for _ in range(n):
            unit.predict(BUNDLE)

    return run


def fmpy_highlevel_steps(path: Path) -> tuple[Callable[[int], None], Callable[[], None]]:
    """fmpy's documented slave API: setReal / doStep / getReal on an FMU2Slave."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    tmp = tempfile.mkdtemp(prefix="bench-fmpy-")
    unzipdir = extract(str(path), tmp)
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench"
    )
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    region = next(v for v in md.modelVariables if v.name == REGION_PARAMETER)
    shoulder = next(int(item.value) for item in region.declaredType.items if item.name == PARAMS[REGION_PARAMETER])
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vrs[REGION_PARAMETER]], [shoulder])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    state = {"t": 0.0}
    tl, fatigue = [vrs["TL"]], [vrs["fatigue"]]

    def run(n: int) -> None:
        t = state["t"]
        for i in range(n):
            fmu.setReal(tl, [0.3 if i & 1 else 0.2])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            fmu.getReal(fatigue)
            t += H
        state["t"] = t

    def close() -> None:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)

    return run, close


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n, r = args.steps, args.repeats
    rows: dict[str, list[float]] = {}

    with FatigueUnit(fmu_path("3ccr", 2), parameters=PARAMS) as unit:
        rows["step_us_fmi2"] = per_call_us(wrapper_steps(unit), n, r)
        rows["predict_bundle_us"] = per_call_us(wrapper_predict(unit), max(1, n // 4), r)
    with FatigueUnit(fmu_path("3ccr", 3), parameters=PARAMS) as unit:
        rows["step_us_fmi3"] = per_call_us(wrapper_steps(unit), n, r)
        rows["predict_bundle_us_fmi3"] = per_call_us(wrapper_predict(unit), max(1, n // 4), r)
    with IsolatedFatigueUnit(fmu_path("3ccr", 2), parameters=PARAMS) as unit:
        rows["step_us_isolated"] = per_call_us(wrapper_steps(unit), max(1, n // 4), r)
    run, close = fmpy_highlevel_steps(fmu_path("3ccr", 2))
    try:
        rows["step_us_fmpy_highlevel"] = per_call_us(run, n, r)
    finally:
        close()

    print(f"{'measure':26s} {'median us':>10s} {'min us':>8s} {'target':>8s}")
    for key, values in rows.items():
        target = TARGETS.get(key)
        print(
            f"{key:26s} {statistics.median(values):10.2f} {min(values):8.2f} {f'<= {target:g}' if target else '':>8s}"
        )
    keys = ["step_us_fmi2", "step_us_fmi3", "step_us_isolated", "step_us_fmpy_highlevel", "predict_bundle_us"]
    print(json.dumps({k: round(statistics.median(rows[k]), 2) for k in keys}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
