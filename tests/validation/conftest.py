"""Fixtures shared by the validation tests: the study's scenario, a scenario file, the command line."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from fatigue_auction.twin.scenario import Scenario, load_scenario
from fatigue_auction.validation.cli.main import main


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario()


@pytest.fixture
def scenario_file(tmp_path: Path) -> Callable[[str], Path]:
    """Write TOML text to a scenario file in the test's directory and return its path."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """Run ``fatigue-auction ARGS`` in this process: (exit code, stdout, stderr)."""

    def run(*argv: str) -> tuple[int, str, str]:
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run
