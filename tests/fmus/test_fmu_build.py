"""The build step: valid, simulatable FMUs with binaries and sources; a hashed cache safe for concurrent use."""

from __future__ import annotations

import zipfile
from concurrent.futures import ProcessPoolExecutor

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fatigue_auction.fmus import build


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache" / "fmus"


@pytest.mark.parametrize("model", build.MODELS)
@pytest.mark.parametrize("fmi", build.FMI_VERSIONS)
def test_validates_and_simulates_with_plain_fmpy(model, fmi):
    path = build.fmu_path(model, fmi)
    assert validate_fmu(str(path)) == []
    names = zipfile.ZipFile(path).namelist()
    platform = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    assert f"binaries/{platform}/fatigue_{model}.so" in names
    assert {
        "sources/model.c",
        "sources/shell.c",
        f"sources/fmi{fmi}.c",
        "sources/config.h",
        "documentation/readme.md",
    } <= set(names)
    if fmi == 3:
        assert "sources/buildDescription.xml" in names
    md = fmpy.read_model_description(str(path))
    assert md.coSimulation.canHandleVariableCommunicationStepSize and md.coSimulation.canGetAndSetFMUstate
    signal = np.array([(0.0, 0.3), (60.0, 0.3)], dtype=[("time", float), ("TL", float)])
    result = fmpy.simulate_fmu(
        str(path), stop_time=60.0, output_interval=0.1, input=signal, output=["fatigue", "residual_capacity"]
    )
    assert result["fatigue"][0] == (0.2 if model == "linear" else 0.0)
    assert np.all(np.diff(result["fatigue"]) >= 0) and result["fatigue"][-1] > result["fatigue"][0]
    assert np.allclose(result["fatigue"] + result["residual_capacity"], 1.0) or model == "linear"


def test_cache_builds_once_and_rebuilds_on_change(private_cache, tmp_path, monkeypatch):
    first = build.fmu_path("ma", 3)
    assert first.parent == private_cache and first.name.startswith("ma-fmi3-")
    mtime = first.stat().st_mtime_ns
    assert build.fmu_path("ma", 3) == first and first.stat().st_mtime_ns == mtime
    # a changed source is a different key
    assert build.source_hash(build.model_dir("ma"), 3) != build.source_hash(build.model_dir("linear"), 3)
    assert build.source_hash(build.model_dir("ma"), 2) != build.source_hash(build.model_dir("ma"), 3)


def _build_in_child(cache: str) -> str:
    import os

    os.environ[build.CACHE_ENV] = cache
    return str(build.fmu_path("linear", 2))


def test_concurrent_builds_are_safe(private_cache):
    with ProcessPoolExecutor(3) as pool:
        paths = list(pool.map(_build_in_child, [str(private_cache.parent)] * 3))
    assert len(set(paths)) == 1
    assert validate_fmu(paths[0]) == []
    assert [p.name for p in private_cache.iterdir()] == [paths[0].rsplit("/", 1)[1]]  # no partial files left


def test_build_all_names(tmp_path):
    paths = build.build_all(tmp_path, fmi=(2, 3))
    assert sorted(p.name for p in paths) == sorted(
        ["linear.fmu", "3ccr.fmu", "ma.fmu", "linear-fmi3.fmu", "3ccr-fmi3.fmu", "ma-fmi3.fmu"]
    )


def test_warnings_are_errors(tmp_path):
    import shutil

    folder = tmp_path / "broken"
    shutil.copytree(build.model_dir("linear"), folder)
    source = (folder / "model.c").read_text()
    helper = "static int unused_helper(void) { return 1; }\n"
    (folder / "model.c").write_text(source.replace("static int working", helper + "static int working"))
    pattern = r"(?s)broken: compiling for FMI 2 failed:.*broken/model.c:\d+:\d+: error: .unused_helper"
    with pytest.raises(build.FMUBuildError, match=pattern):
        build.build_fmu(folder, 2, tmp_path / "broken.fmu")
    assert not (tmp_path / "broken.fmu").exists()


def test_unknown_model_and_version():
    with pytest.raises(build.FMUBuildError, match="unknown fatigue model 'hill'"):
        build.fmu_path("hill")
    with pytest.raises(build.FMUBuildError, match="choose 2 or 3"):
        build.fmu_path("ma", 1)


def test_builds_are_reproducible(tmp_path):
    a = build.build_fmu(build.model_dir("3ccr"), 2, tmp_path / "a" / "3ccr.fmu")
    b = build.build_fmu(build.model_dir("3ccr"), 2, tmp_path / "b" / "3ccr.fmu")
    assert a.read_bytes() == b.read_bytes()
