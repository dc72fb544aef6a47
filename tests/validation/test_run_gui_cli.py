"""``fatigue-auction run --gui --gui-speed X``: the flag's checks and what it passes to the episodes."""

from __future__ import annotations

import math
import sys

import pytest

from fatigue_auction.validation.cli.cmd_run import campaign_inputs
from fatigue_auction.validation.cli.errors import UserError
from fatigue_auction.validation.cli.main import build_parser


@pytest.fixture(autouse=True)
def display(monkeypatch):
    """A display to open the window on (the checks below are about the flags)."""
    monkeypatch.setenv("DISPLAY", ":0")


def _inputs(*argv: str):
    return campaign_inputs(build_parser().parse_args(["run", *argv]))


def test_gui_speed_without_gui_fails_naming_the_flag(cli, tmp_path):
    code, _, err = cli("run", "--gui-speed", "10", "--out", tmp_path / "out", "--episodes", "1", "--cycles", "5")
    assert code == 2
    assert "--gui-speed" in err and "--gui" in err
    assert not (tmp_path / "out").exists()  # refused before anything ran


@pytest.mark.parametrize("bad", ["-1", "nan"])
def test_gui_speed_must_be_positive(bad):
    with pytest.raises(UserError, match="--gui-speed"):
        _inputs("--gui", "--gui-speed", bad)


def test_gui_speed_goes_to_the_episode_options():
    assert _inputs("--gui", "--gui-speed", "10")[2]["gui_speed"] == 10.0
    assert _inputs("--gui", "--gui-speed", "0")[2]["gui_speed"] == math.inf  # 0: as fast as possible
    assert _inputs("--gui", "--gui-speed", "inf")[2]["gui_speed"] == math.inf
    # Not given: the options (and so a results directory's manifest) are those of earlier runs.
    assert "gui_speed" not in _inputs("--gui")[2]
    assert "gui_speed" not in _inputs()[2]


def test_gui_without_a_display_fails_before_any_episode(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(UserError, match="--gui: no display"):
        _inputs("--gui")
    assert "gui_speed" not in _inputs()[2]  # without --gui nothing needs one
