"""Shared fixtures of the FMU tests: a deliberately faulty FMU and a crafter of bad FMU archives."""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest

from fatigue_auction.fmus.build import CFLAGS, FMI_HEADERS, build_fmu, model_dir

# A deliberately broken model for the error paths. It reuses the linear model's variables; its `k`
# parameter selects the fault, which strikes once TL > rest_threshold (0.5 unless set): 1 NaN, 2 fatigue 1.5,
# 3 error status, 4 segfault; 5: an error status from the 51st step on, whatever the load (working_time counts
# the steps).
FAULTY_MODEL_C = r"""
#include <math.h>
#include <signal.h>
#include "shell.h"

const VarInfo model_vars[N_VARS] = {
    [VR_time] = {"time", T_FLOAT, C_INDEPENDENT, -INFINITY, INFINITY},
    [VR_TL] = {"TL", T_FLOAT, C_INPUT, 0.0, 1.0},
    [VR_rest] = {"rest", T_BOOL, C_INPUT, 0.0, 1.0},
    [VR_fatigue] = {"fatigue", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_residual_capacity] = {"residual_capacity", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_failure] = {"failure", T_BOOL, C_OUTPUT, 0.0, 1.0},
    [VR_endurance_time_remaining] = {"endurance_time_remaining", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_working_time] = {"working_time", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_k] = {"k", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_fatigue_start] = {"fatigue_start", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rest_threshold] = {"rest_threshold", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rate_scale] = {"rate_scale", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_der_working_time] = {"der(working_time)", T_FLOAT, C_LOCAL, -INFINITY, INFINITY},
};

const unsigned model_states[N_STATES] = {VR_working_time};
const unsigned model_derivatives[N_STATES] = {VR_der_working_time};

void model_set_defaults(double v[N_VARS]) {
    for (int i = 0; i < N_VARS; i++) v[i] = 0.0;
    v[VR_rest_threshold] = 0.5;
}

const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    (void)v;
    (void)set;
    (void)warning;
    (void)size;
    return NULL;
}

void model_evaluate(double v[N_VARS]) { v[VR_der_working_time] = 0.0; }

const char *model_do_step(double v[N_VARS], double h) {
    (void)h;
    v[VR_working_time] += 1.0;
    v[VR_fatigue] = v[VR_TL] * 0.5;
    if ((int)v[VR_k] == 5 && v[VR_working_time] > 50.0) return "deliberate failure after 50 steps";
    if (v[VR_TL] <= v[VR_rest_threshold]) return NULL;
    switch ((int)v[VR_k]) {
    case 1: v[VR_fatigue] = NAN; break;
    case 2: v[VR_fatigue] = 1.5; break;
    case 3: return "deliberate failure";
    case 4: raise(SIGSEGV); break;
    }
    return NULL;
}
"""


@pytest.fixture(scope="session")
def faulty(tmp_path_factory) -> Path:
    """The faulty model as an FMI 2 FMU, built once per test session."""
    tmp = tmp_path_factory.mktemp("faulty")
    folder = tmp / "faulty"
    shutil.copytree(model_dir("linear"), folder)
    (folder / "model.c").write_text(FAULTY_MODEL_C)
    return build_fmu(folder, 2, tmp / "faulty-fmi2.fmu")


@pytest.fixture(scope="session")
def missing_symbol(tmp_path_factory) -> Path:
    """The linear model as an FMI 2 FMU whose binary does not export fmi2GetRealStatus: rebuilt from the FMU's
    own sources with a linker version script that keeps that one symbol local."""
    tmp = tmp_path_factory.mktemp("missing-symbol")
    unpacked = tmp / "unpacked"
    with zipfile.ZipFile(build_fmu(model_dir("linear"), 2, tmp / "complete.fmu")) as zf:
        zf.extractall(unpacked)
    (tmp / "hide.map").write_text("{ global: *; local: fmi2GetRealStatus; };\n")
    sources = unpacked / "sources"
    binary = next((unpacked / "binaries").glob("*/fatigue_linear.so"))
    subprocess.run(
        [
            os.environ.get("CC") or "cc",
            *CFLAGS,
            f"-I{sources}",
            f"-I{FMI_HEADERS}",
            *(str(sources / n) for n in ("shell.c", "fmi2.c", "model.c")),
            "-o",
            str(binary),
            "-lm",
            f"-Wl,--version-script={tmp / 'hide.map'}",
        ],
        check=True,
    )
    out = tmp / "missing-symbol.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(unpacked.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unpacked).as_posix())
    return out


@pytest.fixture
def craft(tmp_path) -> Callable[..., Path]:
    """``craft(name, src, drop=(), add=(), edit_xml=None)``: a copy of the FMU ``src`` in ``tmp_path`` without
    the entries starting with one of ``drop``, plus the ``add`` (ZipInfo or name, bytes) pairs, its
    modelDescription.xml passed through ``edit_xml``."""

    def make(name: str, src: Path, drop=(), add=(), edit_xml: Callable[[str], str] | None = None) -> Path:
        dst = tmp_path / name
        with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
            for info in zi.infolist():
                if any(info.filename.startswith(d) for d in drop):
                    continue
                data = zi.read(info)
                if edit_xml and info.filename == "modelDescription.xml":
                    data = edit_xml(data.decode()).encode()
                zo.writestr(info, data)
            for entry, data in add:
                zo.writestr(entry, data)
        return dst

    return make


# A model that mishandles its parameters the ways third-party FMUs do, in other words than the 3CC-r model's:
# k above 0.01 is clamped silently; fatigue_start is kept but "has no effect in this version" (a warning that
# names it); setting rate_scale draws a warning that names no parameter.
QUIRKY_MODEL_C = FAULTY_MODEL_C.replace(
    """const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    (void)v;
    (void)set;
    (void)warning;
    (void)size;
    return NULL;
}""",
    """const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    if (v[VR_k] > 0.01) v[VR_k] = 0.01;
    if (set[VR_fatigue_start]) snprintf(warning, size, "fatigue_start has no effect in this version");
    else if (set[VR_rate_scale]) snprintf(warning, size, "rate scaling is experimental");
    return NULL;
}""",
).replace("#include <signal.h>", "#include <signal.h>\n#include <stdio.h>")


@pytest.fixture(scope="session")
def quirky(tmp_path_factory) -> Path:
    """The quirky model as an FMI 2 FMU, built once per test session."""
    tmp = tmp_path_factory.mktemp("quirky")
    folder = tmp / "quirky"
    shutil.copytree(model_dir("linear"), folder)
    assert "if (v[VR_k] > 0.01)" in QUIRKY_MODEL_C
    (folder / "model.c").write_text(QUIRKY_MODEL_C)
    return build_fmu(folder, 2, tmp / "quirky-fmi2.fmu")
