"""The distribution installs one import package, ``fatigue_auction``, and all of the checkout's code in it."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The repository's folders and the subpackages they become (pyproject.toml, [tool.setuptools.package-dir]).
MAPPED = {
    "package": "fatigue_auction",
    "allocators": "fatigue_auction/allocators",
    "fmus": "fatigue_auction/fmus",
    "gym": "fatigue_auction/gym",
    "oracle": "fatigue_auction/oracle",
    "twin": "fatigue_auction/twin",
    "validation": "fatigue_auction/validation",
}
# Top-level entries of a working checkout that the build does not read.
SKIPPED = {".git", "build", "docs", "results", ".hypothesis", ".pytest_cache"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    if not (ROOT / "pyproject.toml").is_file():
        pytest.skip("not run from a checkout")
    out = tmp_path_factory.mktemp("wheel")
    # Built from a copy: setuptools keeps a build/ folder in the source tree, whose stale copies of moved
    # modules would otherwise land in later wheels.
    source = out / "source"
    shutil.copytree(ROOT, source, ignore=lambda folder, names: SKIPPED & set(names) if folder == str(ROOT) else ())
    # No build isolation: the test extra installs the build backend, so nothing is downloaded here.
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "--wheel-dir",
            str(out),
            str(source),
        ],
        check=True,
        capture_output=True,
        cwd=out,
    )
    (path,) = out.glob("fatigue_auction-*.whl")
    with zipfile.ZipFile(path) as archive:
        return archive.namelist()


def test_wheel_installs_only_fatigue_auction(wheel: list[str]) -> None:
    top = {name.split("/")[0] for name in wheel}
    assert {t for t in top if not t.endswith(".dist-info")} == {"fatigue_auction"}
    assert len([t for t in top if t.endswith(".dist-info")]) == 1


def test_wheel_holds_every_module_and_data_file_of_the_checkout(wheel: list[str]) -> None:
    # A subpackage left out of pyproject's explicit list would be missing here.
    tracked = subprocess.run(["git", "ls-files", *MAPPED], cwd=ROOT, capture_output=True, text=True, check=False)
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    expected = {MAPPED[f.split("/", 1)[0]] + "/" + f.split("/", 1)[1] for f in tracked.stdout.split()}
    assert expected and expected <= set(wheel), sorted(expected - set(wheel))


def test_module_entry_point_runs_the_cli() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "fatigue_auction", "--help"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0 and "usage: fatigue-auction" in done.stdout
