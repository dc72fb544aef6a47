"""The type checker (mypy, configured in pyproject.toml) on the installed package, fatigue_auction.

The build maps the repository's folders onto the package's subpackages ([tool.setuptools.package-dir]); an
editable install does that with an import hook that mypy cannot follow, so this installs the current tree
(without dependencies, into build/typecheck/) and checks that copy. The folder stays the same from run to run,
so mypy's cache (.mypy_cache/) keeps its paths; reported paths are mapped back to the repository's files.
Arguments are passed on to mypy. Run: python .ci/typecheck.py
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "build" / "typecheck"
PACKAGE = "fatigue_auction"


def main(argv: list[str]) -> int:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    folders = config["tool"]["setuptools"]["package-dir"]
    shutil.rmtree(TARGET, ignore_errors=True)  # pip --target would keep files of modules since removed
    # No build isolation: setuptools is installed already (the dev extra), so nothing is downloaded.
    install = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
    subprocess.run([*install, "--target", str(TARGET), str(ROOT)], check=True)
    env = {**os.environ, "MYPYPATH": str(TARGET)}
    mypy = [sys.executable, "-m", "mypy", "-p", PACKAGE, *argv]
    result = subprocess.run(mypy, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    out = result.stdout + result.stderr
    installed = TARGET.relative_to(ROOT).as_posix()  # mypy names files under its working directory relatively
    # The longest package name first, so that a subpackage's folder wins over the root package's.
    for name in sorted(folders, key=len, reverse=True):
        for prefix in (f"{TARGET.as_posix()}/", f"{installed}/"):
            out = out.replace(f"{prefix}{name.replace('.', '/')}/", f"{folders[name]}/")
    sys.stdout.write(out)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
