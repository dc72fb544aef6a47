"""Turn a model folder (``config.h``, ``model.c``, ``FMI2.xml``/``FMI3.xml``) plus the shared shell into an FMU.

Each FMU holds the platform binary, compiled here with the machine's C compiler and warnings as errors, and
its sources (so it is a source FMU as well). :func:`fmu_path` keeps built FMUs in a cache keyed by the hash
of everything that goes into them, so a fresh checkout builds on first use and an edited ``model.c`` is
rebuilt; concurrent builds from several processes are safe (each writes a private file, then renames it).
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterable
from pathlib import Path

import fmpy

from fatigue_auction.fmus.models import MODELS

HERE = Path(__file__).resolve().parent
SHELL_DIR = HERE / "shell"
FMI_VERSIONS = (2, 3)
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-D_POSIX_C_SOURCE=200809L")
# fmpy's copies of the standard headers (fmi2Functions.h there adds no function-name prefix).
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
CACHE_ENV = "FATIGUE_AUCTION_CACHE"


class FMUBuildError(RuntimeError):
    """A model folder that cannot be built; the message names the folder and the compiler's complaint."""


def model_dir(model: str) -> Path:
    """The folder of the project's model ``model`` (a name of the model table)."""
    if model not in MODELS:
        raise FMUBuildError(f"unknown fatigue model {model!r}; the project's models are {', '.join(MODELS)}")
    return MODELS[model].folder


def fmu_filename(model: str, fmi: int) -> str:
    """``3ccr.fmu`` for FMI 2, ``3ccr-fmi3.fmu`` for FMI 3."""
    return f"{model}.fmu" if fmi == 2 else f"{model}-fmi{fmi}.fmu"


def cache_dir() -> Path:
    root = os.environ.get(CACHE_ENV)
    return (Path(root) if root else Path.home() / ".cache" / "fatigue-auction") / "fmus"


def fmu_path(model: str, fmi: int = 2) -> Path:
    """The built FMU of ``model`` for FMI ``fmi`` (2 or 3), building it into the cache on first use."""
    folder = model_dir(model)
    _check_fmi(fmi)
    if fmi not in MODELS[model].fmi:
        raise FMUBuildError(f"fatigue model {model!r} is not built for FMI {fmi}")
    target = cache_dir() / f"{model}-fmi{fmi}-{source_hash(folder, fmi)[:16]}.fmu"
    if not target.exists():
        build_fmu(folder, fmi, target)
    return target


def build_all(out_dir: str | Path, fmi: Iterable[int] = FMI_VERSIONS) -> list[Path]:
    """Build every project model for each of the FMI versions it supports into ``out_dir``; returns the written
    paths."""
    out = Path(out_dir)
    return [build_fmu(model_dir(m), v, out / fmu_filename(m, v)) for v in fmi for m in MODELS if v in MODELS[m].fmi]


def source_hash(folder: Path, fmi: int) -> str:
    """Hash of everything a build of ``folder`` depends on: sources, headers, flags and compiler."""
    h = hashlib.sha256()
    setup = (f"fmi{fmi}", " ".join(CFLAGS), _compiler_id(), fmpy.platform, f"fmpy {fmpy.__version__}")
    h.update("\0".join(setup).encode() + b"\0")
    for path in _inputs(folder, fmi):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def build_fmu(folder: str | Path, fmi: int, out_path: str | Path) -> Path:
    """Compile ``folder`` with the shared shell into the FMU ``out_path`` (written atomically)."""
    folder, out_path = Path(folder), Path(out_path)
    _check_fmi(fmi)
    xml = folder / f"FMI{fmi}.xml"
    if not xml.is_file():
        raise FMUBuildError(f"{folder}: no FMI{fmi}.xml model description")
    identifier = _model_identifier(xml)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="fmu-build-") as tmp:
        root = Path(tmp)
        sources = root / "sources"
        sources.mkdir()
        for path in _inputs(folder, fmi):
            if path.name not in ("FMI2.xml", "FMI3.xml", "readme.md"):
                shutil.copy2(path, sources / path.name)
        (root / "documentation").mkdir()
        shutil.copy2(folder / "readme.md", root / "documentation" / "readme.md")
        platform_dir = fmpy.platform if fmi == 2 else fmpy.platform_tuple
        binary = root / "binaries" / platform_dir / f"{identifier}{fmpy.sharedLibraryExtension}"
        binary.parent.mkdir(parents=True)
        c_files = [str(sources / n) for n in ("shell.c", f"fmi{fmi}.c", "model.c")]
        cmd = [_compiler(), *CFLAGS, f"-I{sources}", f"-I{FMI_HEADERS}", *c_files, "-o", str(binary), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)  # its error is reported below
        if proc.returncode != 0:
            complaint = proc.stderr.strip()
            for path in _inputs(folder, fmi):  # point at the files the user edits, not the temporary copies
                complaint = complaint.replace(str(sources / path.name), str(path))
            raise FMUBuildError(f"{folder}: compiling for FMI {fmi} failed:\n{complaint}")
        shutil.copy2(xml, root / "modelDescription.xml")
        # Private temporary name in the target folder, then an atomic rename: concurrent builders never
        # see a half-written FMU, and the last identical copy wins.
        fd, partial = tempfile.mkstemp(prefix=f".{out_path.name}.", suffix=".part", dir=out_path.parent)
        os.close(fd)
        try:
            with zipfile.ZipFile(partial, "w") as zf:
                for path in sorted(root.rglob("*")):
                    if path.is_file():
                        zf.writestr(_entry(path.relative_to(root).as_posix()), path.read_bytes())
            os.replace(partial, out_path)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    return out_path


def _entry(name: str) -> zipfile.ZipInfo:
    """A zip entry with fixed time stamp and mode, so that the same sources give the same FMU bytes."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
    return info


def _inputs(folder: Path, fmi: int) -> list[Path]:
    names = [
        SHELL_DIR / "shell.h",
        SHELL_DIR / "shell.c",
        SHELL_DIR / f"fmi{fmi}.c",
        folder / "config.h",
        folder / "model.c",
        folder / f"FMI{fmi}.xml",
        folder / "readme.md",
    ]
    if fmi == 3:
        names.append(folder / "buildDescription.xml")
    missing = [str(p) for p in names if not p.is_file()]
    if missing:
        raise FMUBuildError(f"{folder}: missing source file(s): {', '.join(missing)}")
    return names


def _model_identifier(xml: Path) -> str:
    import xml.etree.ElementTree as ET

    cs = ET.parse(xml).getroot().find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise FMUBuildError(f"{xml}: no CoSimulation element with a modelIdentifier")
    return cs.get("modelIdentifier", "")


def _check_fmi(fmi: int) -> None:
    if fmi not in FMI_VERSIONS:
        raise FMUBuildError(f"FMI version {fmi!r} is not supported; choose 2 or 3")


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise FMUBuildError("no C compiler found: install cc/gcc/clang or set CC to build the fatigue FMUs")
    return cc


@functools.cache
def _compiler_id() -> str:
    """First line of ``cc --version``: a compiler upgrade is a new cache key."""
    try:
        # A compiler that fails to say its version is keyed by its name.
        out = subprocess.run([_compiler(), "--version"], capture_output=True, text=True, check=False).stdout
        return out.splitlines()[0] if out else _compiler()
    except (OSError, FMUBuildError):
        return "unknown"


if __name__ == "__main__":  # python -m fmus.build OUT_DIR
    for p in build_all(sys.argv[1] if len(sys.argv) > 1 else "."):
        print(p)
