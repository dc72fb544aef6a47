"""Planning and running a campaign: many episodes, in parallel processes or on a Dask cluster.

An episode function is any module-level (picklable) callable ``fn(spec: EpisodeSpec) -> EpisodeOutput``.
:func:`run_campaign` runs it for every spec not yet finished in the output directory and writes each result
through :class:`~fatigue_auction.validation.campaign.results.ResultsWriter`.

Who writes: the workers only compute; every episode's output travels back to the driver process, which writes
it. So the bytes on disk do not depend on the engine, the number of workers or the workers' machines (no
shared file system needed for Dask), and one process owns the directory.

Engines:
- local (default): a ``ProcessPoolExecutor`` with ``workers`` processes (default: the cores this process may
  use), started by ``forkserver`` (``spawn`` where that is missing) so no simulator, FMU or thread of the
  driver is inherited; at most ``workers`` episodes are in flight. When a worker dies (``os._exit``, a segfault in a
  native library), the pool breaks and the episodes in flight are suspects: each is rerun alone in its own
  process, those that die again are recorded as failures, and a new pool carries on with the rest.
- Dask (``scheduler=`` an address like ``tcp://host:8786``, a ``LocalCluster`` or a ``distributed.Client``):
  the same episodes as Dask tasks; workers must run one thread each (fmpy FMUs are not thread-safe) and must be
  able to import the episode function's module. Dask retries a task whose worker died; one that still ends
  ``KilledWorker`` (which may strike an innocent task queued on the same worker) is rerun alone at the end
  and recorded as a failure if its worker dies again.

Progress: a tqdm bar on stderr when it is a terminal, over episodes, or over simulated seconds for a single
wave of long episodes whose function takes a ``progress`` callback (``episode_s`` given; the rule and the
wiring are in :mod:`~fatigue_auction.validation.campaign.progress`).

Workers ignore SIGINT; Ctrl-C in the driver stops the workers, keeps every finished episode and raises
:class:`CampaignInterrupted` (a ``KeyboardInterrupt``). Running the same campaign again finishes the rest.
SIGTERM to the driver does the same (``kill``, a service manager, a batch system's time limit), unless the
caller has a SIGTERM handler of its own. A campaign started with SIGINT ignored (a background job of a
non-interactive shell, ``nohup``) stays deaf to Ctrl-C, as whoever started it meant; SIGTERM still stops it
cleanly.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import threading
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing.context import ForkServerContext, SpawnContext
from pathlib import Path
from typing import Any

import numpy as np

from fatigue_auction.validation.campaign.progress import SimulatedFeed, bar_shown, choose_bar, make_bar
from fatigue_auction.validation.campaign.results import (
    CYCLES_KEY,
    EpisodeOutput,
    EpisodeSpec,
    Failure,
    Manifest,
    ResultsError,
    ResultsWriter,
    check_output,
    check_spec,
)

__all__ = [
    "CampaignError",
    "CampaignInterrupted",
    "CampaignResult",
    "EpisodeFn",
    "EpisodeOutput",
    "EpisodeSpec",
    "Failure",
    "Manifest",
    "default_workers",
    "episode_seed",
    "plan_campaign",
    "run_campaign",
]

# Called as fn(spec), or as fn(spec, progress=callback) when the campaign shows simulated seconds (episode_s).
EpisodeFn = Callable[..., EpisodeOutput]


class CampaignError(ValueError):
    """A campaign that cannot start (bad specs, unpicklable function, unusable cluster); names the problem."""


@dataclass
class CampaignResult:
    """What one call of :func:`run_campaign` did."""

    out_dir: Path
    done: list[EpisodeSpec] = field(default_factory=list)
    skipped: list[EpisodeSpec] = field(default_factory=list)  # finished by an earlier run
    failed: list[Failure] = field(default_factory=list)


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during a campaign; ``result`` says what was finished and kept, ``signum`` which signal
    stopped it (the exit status of a process stopped by it is 128 + ``signum``)."""

    def __init__(self, result: CampaignResult, signum: int = signal.SIGINT) -> None:
        how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
        super().__init__(
            f"{how}: {len(result.done)} episodes written this run, "
            f"{len(result.skipped)} from before, kept in {result.out_dir}"
        )
        self.result, self.signum = result, int(signum)


class _Terminated(KeyboardInterrupt):
    """SIGTERM in the driver, raised where Ctrl-C raises ``KeyboardInterrupt``."""


@contextlib.contextmanager
def _sigterm_stops_cleanly() -> Iterator[None]:
    """While the block runs (in the main thread), SIGTERM raises :class:`_Terminated`, so that it stops a campaign
    as Ctrl-C does. Only where SIGTERM has its default action: a caller's own handler is left alone. A second
    SIGTERM during the clean-up ends the process at once, as SIGTERM usually does."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        yield
        return

    def stop(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise _Terminated()

    signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


# ----------------------------------------------------------------------------------------------- planning


def episode_seed(seed: int, episode: int) -> int:
    """The seed of episode ``episode`` of a campaign seeded ``seed``: independent streams per episode, the
    same for every method (common random numbers, so methods are compared on the same arrivals)."""
    state = np.random.SeedSequence(seed, spawn_key=(episode,)).generate_state(1, dtype=np.uint64)[0]
    return int(state >> np.uint64(1))  # 63 bits: fits a signed Parquet int64


def plan_campaign(
    methods: Sequence[str], episodes: int, seed: int, config: Mapping[str, Any] | None = None, first_episode: int = 0
) -> list[EpisodeSpec]:
    """Specs for ``episodes`` episodes of each method, episode-major (an interrupted campaign leaves the
    methods with about as many episodes each)."""
    if not methods:
        raise CampaignError("no methods to run")
    if len(set(methods)) != len(methods):
        raise CampaignError(f"methods listed twice: {', '.join(methods)}")
    if episodes < 1:
        raise CampaignError(f"episodes must be >= 1, got {episodes}")
    cfg = dict(config or {})
    return [
        EpisodeSpec(m, e, episode_seed(seed, e), cfg)
        for e in range(first_episode, first_episode + episodes)
        for m in methods
    ]


def default_workers() -> int:
    """The number of cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


# ----------------------------------------------------------------------------------------------- the engine


def run_campaign(
    fn: EpisodeFn,
    specs: Iterable[EpisodeSpec],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    manifest: Manifest | None = None,
    progress: bool = True,
    episode_s: float | None = None,
) -> CampaignResult:
    """Run ``fn`` for every spec not already finished in ``out_dir`` (see the module docstring).

    ``workers``: processes of the local engine (default: all cores; ignored with a scheduler). ``scheduler``:
    a Dask address, ``LocalCluster`` or ``Client``. ``manifest``: what the caller knows of the campaign
    (scenario, options, FMU hashes, command line). ``progress``: a tqdm bar on stderr when it is a terminal.
    ``episode_s``: the simulated seconds of every episode, given when ``fn`` takes a ``progress`` keyword
    (called with the simulated seconds done): a lone episode, or one wave of long ones, then shows a bar over
    simulated time (see :mod:`~fatigue_auction.validation.campaign.progress`).
    Raises :class:`CampaignError` or :class:`~fatigue_auction.validation.campaign.results.ResultsError` before
    any work for a bad campaign or a directory holding a different one, :class:`CampaignInterrupted` on Ctrl-C.
    """
    specs = list(specs)
    _check_campaign(fn, specs)
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise CampaignError(f"workers must be >= 1, got {workers}")
    result = CampaignResult(Path(out_dir))
    with _sigterm_stops_cleanly(), ResultsWriter(out_dir) as writer:
        writer.write_manifest(manifest or Manifest(), specs)
        finished = writer.committed()
        pending: list[EpisodeSpec] = []
        for spec in specs:
            (result.skipped if spec.key in finished else pending).append(spec)
        if not pending:
            writer.write_episodes()
            return result
        n_workers = min(workers, len(pending))
        # Dask: no feed from its workers, so the bar over episodes.
        kind = "episodes" if scheduler is not None else choose_bar(len(pending), n_workers, episode_s)
        shown = bar_shown(progress)
        bar = make_bar(kind, len(pending), episode_s, shown)
        # The feed of the simulated-seconds bar only when that bar is seen (else: no manager, no callbacks).
        feed = SimulatedFeed(bar, _mp_context(fn).Manager()) if kind == "simulated" and shown else None
        engine = (
            _run_dask(fn, pending, scheduler)
            if scheduler is not None
            else _run_local(fn, pending, n_workers, feed.queue if feed is not None else None)
        )
        cycles, start = 0, time.monotonic()
        try:
            for spec, outcome in engine:
                failure = outcome if isinstance(outcome, Failure) else None
                if isinstance(outcome, EpisodeOutput):
                    try:
                        writer.write_episode(spec, outcome)
                        result.done.append(spec)
                        cycles += int(outcome.summary.get(CYCLES_KEY, 0))
                    except ResultsError as exc:
                        failure = Failure.of(spec, "invalid output", str(exc))
                if failure is not None:
                    writer.write_failure(failure)
                    result.failed.append(failure)
                elapsed = max(time.monotonic() - start, 1e-9)
                postfix = f"{cycles / elapsed:,.0f} cycles/s, {len(result.failed)} failed"
                if feed is not None:
                    feed.note(f"{len(result.done)}/{len(pending)} episodes, {postfix}")
                elif kind == "episodes":
                    bar.set_postfix_str(postfix, refresh=False)
                    bar.update()
        except KeyboardInterrupt as exc:
            signum = signal.SIGTERM if isinstance(exc, _Terminated) else signal.SIGINT
            raise CampaignInterrupted(result, signum) from None
        finally:
            engine.close()
            if feed is not None:
                feed.close()
            bar.close()
            writer.write_episodes()
    return result


def _check_campaign(fn: EpisodeFn, specs: list[EpisodeSpec]) -> None:
    seen: set[tuple[str, int]] = set()
    for spec in specs:
        if not isinstance(spec, EpisodeSpec):
            raise CampaignError(f"not an EpisodeSpec: {spec!r}")
        try:
            check_spec(spec)
        except ResultsError as exc:
            raise CampaignError(str(exc)) from None
        if spec.key in seen:
            raise CampaignError(f"episode {spec} is listed twice")
        seen.add(spec.key)
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise CampaignError(
            f"the episode function {fn!r} cannot be sent to worker processes ({exc}); use a module-level function"
        ) from None
    for spec in specs[:1]:  # the configs are usually one shared dict
        try:
            pickle.dumps(spec.config)
        except Exception as exc:
            raise CampaignError(f"{spec}: config cannot be sent to worker processes ({exc})") from None


def _call_episode(fn: EpisodeFn, spec: EpisodeSpec, reports: Any = None) -> EpisodeOutput | Failure:
    """Run one episode in a worker; an exception becomes a Failure so only a dying process breaks a pool.
    ``reports``: the driver's simulated-progress queue (then ``fn`` gets a ``progress`` callback)."""
    try:
        if reports is not None:
            from fatigue_auction.validation.campaign.progress import Reporter

            return check_output(spec, fn(spec, progress=Reporter(reports, spec.key)))
        return check_output(spec, fn(spec))
    except ResultsError as exc:
        return Failure.of(spec, "invalid output", str(exc))
    except (Exception, SystemExit) as exc:
        return Failure.of(spec, "exception", f"{type(exc).__name__}: {exc}", traceback.format_exc())


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle


def _mp_context(fn: EpisodeFn) -> SpawnContext | ForkServerContext:
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    # The fork server imports the episode's module once, so a worker (or a pool restarted after a crash)
    # starts with its imports done. Importing creates no simulator or FMU instance; those live in episodes.
    # Has no effect once this process's fork server runs.
    ctx.set_forkserver_preload([fn.__module__])
    return ctx


def _died(spec: EpisodeSpec, exitcode: int | None) -> Failure:
    if exitcode is not None and exitcode < 0:
        try:
            how = f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            how = f"killed by signal {-exitcode}"
    else:
        how = f"exit code {exitcode}"
    return Failure.of(
        spec,
        "worker died",
        f"the worker process running {spec} died ({how}); its messages, if any, are on the campaign's stderr",
    )


def _run_local(
    fn: EpisodeFn, specs: list[EpisodeSpec], workers: int, reports: Any = None
) -> Generator[tuple[EpisodeSpec, EpisodeOutput | Failure], None, None]:
    ctx = _mp_context(fn)
    queue = deque(specs)
    while queue:
        pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_ignore_sigint)
        in_flight: dict[Any, EpisodeSpec] = {}
        suspects: list[EpisodeSpec] = []
        finished = False
        try:
            while (queue or in_flight) and not suspects:
                while queue and len(in_flight) < workers:
                    spec = queue.popleft()
                    try:
                        in_flight[pool.submit(_call_episode, fn, spec, reports)] = spec
                    except BrokenProcessPool:
                        # Broke while idle: with nothing in flight to blame, isolate this one (progress).
                        if in_flight:
                            queue.appendleft(spec)
                        else:
                            suspects.append(spec)
                        break
                if suspects:
                    break
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    spec = in_flight.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        suspects.append(spec)
                        continue
                    yield spec, outcome
                if suspects:  # a worker died: everything in flight was lost with it
                    suspects += in_flight.values()
            finished = True
        finally:
            _stop_pool(pool, kill=not finished)
        yield from _run_isolated(fn, suspects, workers, ctx, reports)


def _stop_pool(pool: ProcessPoolExecutor, kill: bool) -> None:
    if kill:
        # Interrupted or closed early: the running episodes are abandoned, so do not wait for them.
        terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
        if terminate is not None:
            terminate()
        else:
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _isolated_main(
    fn: EpisodeFn, spec: EpisodeSpec, conn: multiprocessing.connection.Connection, reports: Any = None
) -> None:
    _ignore_sigint()
    conn.send(_call_episode(fn, spec, reports))
    conn.close()


def _run_isolated(
    fn: EpisodeFn, specs: list[EpisodeSpec], workers: int, ctx: SpawnContext | ForkServerContext, reports: Any = None
) -> Generator[tuple[EpisodeSpec, EpisodeOutput | Failure], None, None]:
    """Each spec in a process of its own (``workers`` at a time), so a death is pinned on its episode."""
    queue = deque(specs)
    running: dict[multiprocessing.connection.Connection, tuple[Any, EpisodeSpec]] = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                spec = queue.popleft()
                receiver, sender = ctx.Pipe(duplex=False)
                process = ctx.Process(target=_isolated_main, args=(fn, spec, sender, reports), daemon=True)
                process.start()
                sender.close()  # so the receiver sees EOF when the child dies
                running[receiver] = (process, spec)
            for receiver in _ready(list(running)):
                process, spec = running.pop(receiver)
                try:
                    outcome = receiver.recv()
                except EOFError:
                    outcome = None
                receiver.close()
                process.join()
                yield spec, outcome if outcome is not None else _died(spec, process.exitcode)
    finally:
        for receiver, (process, _) in running.items():
            process.terminate()
            process.join()
            receiver.close()


def _ready(receivers: list[multiprocessing.connection.Connection]) -> list[multiprocessing.connection.Connection]:
    """The receivers with something to read (or closed), in the order multiprocessing.connection.wait gives
    them (it returns the objects it is given; this says so to the type checker)."""
    given = {id(r): r for r in receivers}
    return [given[id(r)] for r in multiprocessing.connection.wait(receivers)]


def _run_dask(
    fn: EpisodeFn, specs: list[EpisodeSpec], scheduler: Any
) -> Generator[tuple[EpisodeSpec, EpisodeOutput | Failure], None, None]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise CampaignError("--scheduler needs Dask: pip install 'fatigue-auction[dask]'") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, set_as_default=False) if own else scheduler
    except (OSError, TimeoutError, ValueError) as exc:
        raise CampaignError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from None
    pending: dict[str, tuple[Any, EpisodeSpec]] = {}
    try:
        threaded = {w: n for w, n in client.nthreads().items() if n != 1}
        if threaded:
            worker, n = next(iter(threaded.items()))
            raise CampaignError(
                f"Dask worker {worker} runs {n} threads; fmpy FMUs are not thread-safe: start "
                f"workers with --nthreads 1 (and --nworkers for more processes)"
            )
        token = uuid.uuid4().hex[:8]
        for spec in specs:
            key = f"episode-{spec.method}-{spec.episode:05d}-{token}"
            pending[key] = (client.submit(_call_episode, fn, spec, key=key, pure=False), spec)
        suspects = []
        for future in as_completed([f for f, _ in pending.values()], loop=client.loop):
            _, spec = pending.pop(future.key)
            try:
                outcome = future.result()
            except Exception:  # KilledWorker: this task was on workers that died, maybe not by its fault
                suspects.append(spec)
                continue
            finally:
                future.release()  # the result has been taken: free it on the cluster
            yield spec, outcome
        for spec in suspects:  # alone on the cluster, a death is this episode's own
            key = f"episode-{spec.method}-{spec.episode:05d}-{token}-alone"
            future = client.submit(_call_episode, fn, spec, key=key, pure=False)
            pending[key] = (future, spec)
            try:
                outcome = future.result()
            except Exception as exc:
                outcome = Failure.of(spec, "worker died", f"{type(exc).__name__}: {exc}")
            del pending[key]
            future.release()
            yield spec, outcome
    finally:
        if pending:
            client.cancel([f for f, _ in pending.values()])
        if own:
            client.close()
