"""The campaign's progress bar: which bar the rule picks, and the simulated-seconds bar fed by the episodes.

The episode function here reports fabricated simulated seconds; these tests are about the wiring, not the
physics.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pyarrow as pa
import pytest

from fatigue_auction.validation.campaign import engine, progress
from fatigue_auction.validation.campaign.engine import EpisodeOutput, EpisodeSpec, plan_campaign, run_campaign
from fatigue_auction.validation.campaign.progress import LONG_EPISODE_S, choose_bar

EPISODE_S = 300.0


def reporting_episode(spec: EpisodeSpec, progress=None) -> EpisodeOutput:
    """Reports its simulated seconds like Episode.run: once per simulated minute and at the end."""
    seconds = spec.config.get("seconds", EPISODE_S)
    if progress is not None:
        for t in np.arange(60.0, seconds, 60.0):
            progress(t)
        progress(seconds)
    table = pa.table({"cycle": np.arange(3, dtype=np.int64)})
    return EpisodeOutput({"cycles": table}, {"cycles": 3})


@pytest.mark.parametrize(
    "n, workers, seconds, kind",
    [
        (1, 1, 250.0, "simulated"),  # a lone episode: followed in simulated time, however long
        (1, 4, 250.0, "simulated"),
        (2, 2, LONG_EPISODE_S, "simulated"),  # one wave of long episodes
        (2, 4, 8 * 3600.0, "simulated"),
        (2, 2, 250.0, "episodes"),  # one wave of short ones: they end together soon anyway
        (3, 2, 8 * 3600.0, "episodes"),  # more than one wave: the episodes bar moves
        (40, 2, 250.0, "episodes"),
        (1, 1, None, "episodes"),  # an episode function without a progress callback
    ],
)
def test_which_bar(n, workers, seconds, kind):
    assert choose_bar(n, workers, seconds) == kind


def test_bars_show_only_on_a_terminal(monkeypatch):
    class Stream:
        def __init__(self, tty):
            self.tty = tty

        def isatty(self):
            return self.tty

    monkeypatch.setattr(progress.sys, "stderr", Stream(False))
    assert not progress.bar_shown(True)
    monkeypatch.setattr(progress.sys, "stderr", Stream(True))
    assert progress.bar_shown(True) and not progress.bar_shown(False)


class RecordingBar:
    """A stand-in for tqdm that keeps what it was told."""

    made: ClassVar[list[RecordingBar]] = []  # every bar made, across instances (reset by the fixture)

    def __init__(self, total=None, unit="", desc="", disable=False, **_):
        self.total, self.unit, self.desc, self.disable = total, unit, desc, disable
        self.n, self.updates, self.postfixes, self.closed = 0.0, [], [], False
        RecordingBar.made.append(self)

    def update(self, n=1):
        self.n += n
        self.updates.append(n)

    def set_postfix_str(self, s, refresh=True):
        self.postfixes.append(s)

    def close(self):
        self.closed = True


@pytest.fixture
def bars(monkeypatch):
    RecordingBar.made = []
    monkeypatch.setattr(progress, "tqdm", RecordingBar)
    monkeypatch.setattr(engine, "bar_shown", lambda asked: asked)  # as if stderr were a terminal
    return RecordingBar.made


@pytest.mark.parametrize("workers, seconds", [(1, EPISODE_S), (2, LONG_EPISODE_S)])
def test_the_simulated_bar_gets_every_episodes_callbacks(bars, tmp_path, workers, seconds):
    specs = plan_campaign(["paper"], workers, seed=1, config={"seconds": seconds})  # one wave
    result = run_campaign(reporting_episode, specs, tmp_path, workers=workers, episode_s=seconds)
    assert len(result.done) == workers
    (bar,) = bars
    assert (bar.unit, bar.desc, bar.total) == ("s", "simulated", workers * seconds)
    assert bar.n == pytest.approx(workers * seconds) and bar.closed  # every callback arrived
    assert len(bar.updates) == seconds // 60 * workers
    assert bar.postfixes[-1].startswith(f"{workers}/{workers} episodes")


def test_many_episodes_keep_the_episodes_bar(bars, tmp_path):
    specs = plan_campaign(["baseline", "paper"], 2, seed=1)
    run_campaign(reporting_episode, specs, tmp_path, workers=2, episode_s=EPISODE_S)
    (bar,) = bars
    assert (bar.unit, bar.total, bar.n) == ("episode", 4, 4)


def test_no_callbacks_when_the_bar_is_not_shown(bars, tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "SimulatedFeed", lambda *a: pytest.fail("a feed for a bar nobody sees"))
    specs = plan_campaign(["paper"], 1, seed=1)
    run_campaign(reporting_episode, specs, tmp_path, workers=1, episode_s=EPISODE_S, progress=False)
    (bar,) = bars
    assert bar.unit == "s" and bar.disable and bar.n == 0  # no feed, no Manager, no callbacks


def test_the_campaign_episode_reports_its_simulated_seconds(paper):
    from fatigue_auction.validation.campaign.episode import episode_config, run_episode
    from fatigue_auction.validation.campaign.start import episode_seconds

    options = {"cycles": 20, "oracle": "off"}
    assert episode_seconds(paper, options) == pytest.approx(2.0)  # 20 cycles at 10 Hz
    assert episode_seconds(paper, {}) == pytest.approx(paper.data["episode"]["cycles"] / 10.0)
    (spec,) = plan_campaign(["paper"], 1, seed=1, config=episode_config(paper, options, b"k" * 32))
    seen = []
    run_episode(spec, progress=seen.append)
    assert seen == [pytest.approx(2.0)]  # shorter than a simulated minute: the end only
