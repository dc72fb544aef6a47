"""The campaign's progress bar: which one, when it shows, and how episodes in other processes feed it.

The rule (:func:`choose_bar`): a campaign of many short episodes shows a bar over episodes; one that runs a
single wave of episodes (no more than the workers, all at once) shows a bar over *simulated seconds* when that
wave is worth watching, i.e. a lone episode or episodes of at least :data:`LONG_EPISODE_S` each: there, a bar
over episodes would sit at 0 until the very end. Any bar shows only when asked for and stderr is a terminal
(:func:`bar_shown`, the one place of that rule), so logs and pipes get no bar lines.

The simulated-seconds bar is fed by each episode's ``progress`` callback
(:meth:`~fatigue_auction.twin.master.Episode.run` calls it once per simulated minute). The episodes run in
worker processes, so the callback puts ``(episode, seconds)`` on a multiprocessing Manager queue, and one
thread of the driver (:class:`SimulatedFeed`) is the bar's only writer. The local engine (process pool, and
its reruns in isolated processes) is wired; a Dask campaign keeps the bar over episodes.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Callable, Hashable
from typing import Any, Literal

from tqdm import tqdm

# An episode this long (simulated seconds) is followed in simulated time when its wave is the whole campaign.
LONG_EPISODE_S = 3600.0

BarKind = Literal["episodes", "simulated"]


def bar_shown(progress: bool) -> bool:
    """Whether a bar shows: asked for (``progress``) and stderr is a terminal."""
    return progress and sys.stderr.isatty()


def choose_bar(n_episodes: int, workers: int, episode_s: float | None) -> BarKind:
    """ "simulated" for one wave (``n_episodes`` <= ``workers``) of a lone episode or of episodes of at least
    :data:`LONG_EPISODE_S` simulated seconds each; "episodes" otherwise, and when the episodes' length is not
    known (``episode_s`` None: an episode function without a progress callback)."""
    if episode_s is None or n_episodes < 1 or n_episodes > workers:
        return "episodes"
    return "simulated" if n_episodes == 1 or episode_s >= LONG_EPISODE_S else "episodes"


def make_bar(kind: BarKind, n_episodes: int, episode_s: float | None, shown: bool) -> tqdm:
    """The tqdm bar of ``kind`` (disabled unless ``shown``)."""
    if kind == "simulated":
        if episode_s is None:
            raise ValueError("a bar over simulated seconds needs the episodes' simulated seconds (episode_s)")
        # Whole seconds (the feed moves it by whole seconds too): "60/28800 s", not "60.0/28800.0".
        return tqdm(
            total=round(n_episodes * float(episode_s)),
            unit="s",
            desc="simulated",
            dynamic_ncols=True,
            disable=not shown,
        )
    return tqdm(total=n_episodes, unit="episode", desc="episodes", dynamic_ncols=True, disable=not shown)


class Reporter:
    """An episode's ``progress`` callback in a worker: its simulated seconds done, onto the driver's queue."""

    def __init__(self, queue: Any, key: Hashable) -> None:
        self.queue, self.key = queue, key

    def __call__(self, simulated_s: float) -> None:
        self.queue.put((self.key, float(simulated_s)))


class SimulatedFeed:
    """The driver's end: a Manager queue the workers' :class:`Reporter` put on, and a thread that moves the
    simulated-seconds bar by each episode's advance (the callbacks give seconds done, not increments).

    ``manager``: a started ``multiprocessing`` Manager (its queue can be sent to pool workers)."""

    _STOP = None

    def __init__(self, bar: tqdm, manager: Any) -> None:
        self.bar, self.manager = bar, manager
        self.queue = manager.Queue()
        self._done: dict[Hashable, int] = {}  # whole simulated seconds per episode
        self._thread = threading.Thread(target=self._follow, name="simulated-progress", daemon=True)
        self._thread.start()

    def reporter(self, key: Hashable) -> Callable[[float], None]:
        return Reporter(self.queue, key)

    def note(self, postfix: str) -> None:
        """A postfix for the bar, written by the feed's thread (the bar has one writer)."""
        self.queue.put(("postfix", postfix))

    def _follow(self) -> None:
        while True:
            try:
                item = self.queue.get()
            except (EOFError, OSError):  # the manager went away (interrupted)
                return
            if item is self._STOP:
                return
            key, value = item
            if key == "postfix":
                self.bar.set_postfix_str(value, refresh=False)
                continue
            before = self._done.get(key, 0)
            if round(value) > before:
                self._done[key] = round(value)
                self.bar.update(round(value) - before)

    def close(self) -> None:
        """Stop the thread (after the updates already queued) and the manager."""
        with contextlib.suppress(EOFError, OSError):  # the manager already gone with a Ctrl-C
            self.queue.put(self._STOP)
        self._thread.join(timeout=5)
        with contextlib.suppress(OSError):  # already gone with a Ctrl-C
            self.manager.shutdown()
