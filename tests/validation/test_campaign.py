"""The campaign engine: determinism across engines and worker counts, resume, failures, Ctrl-C.

The episode function here fabricates tables from the seed with numpy: these tests are about the
infrastructure, not the physics.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from fatigue_auction.validation.campaign import results
from fatigue_auction.validation.campaign.engine import (
    CampaignError,
    EpisodeOutput,
    EpisodeSpec,
    Manifest,
    episode_seed,
    plan_campaign,
    run_campaign,
)

HERE = Path(__file__).resolve().parent
METHODS = ["baseline", "paper"]
EPISODES = 6
MANIFEST = Manifest(scenario={"auction": {"w3": 0.5}}, options={"cycles": 40}, command=["test"])


def synthetic_episode(spec: EpisodeSpec) -> EpisodeOutput:
    """A deterministic stand-in for an episode; ``config["actions"]`` makes chosen episodes misbehave."""
    action = spec.config.get("actions", {}).get(f"{spec.method}/{spec.episode}")
    if action == "raise":
        raise ValueError(f"synthetic failure in {spec}")
    if action == "exit":
        os._exit(3)
    if action == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    time.sleep(spec.config.get("sleep", 0.0))
    rng = np.random.default_rng(spec.seed)
    n = spec.config.get("cycles", 40)
    fatigue = np.cumsum(rng.random(n)) * 0.01
    rounds = np.arange(0, n, 5)
    value = rng.normal(10.0, 1.0, rounds.size)
    tables = {
        "cycles": pa.table(
            {"cycle": np.arange(n), "fatigue": fatigue, "colour": rng.choice(["green", "yellow", "red"], n)}
        ),
        "rounds": pa.table({"cycle": rounds, "value": value, "optimum": value + rng.random(rounds.size)}),
        "timings": pa.table({"cycle": rounds, "allocator_s": [time.perf_counter() for _ in rounds]}),
    }
    summary = {"cycles": n, "mean_fatigue": fatigue.mean(), "products": rng.integers(0, 9), "method": spec.method}
    summary["label"] = summary.pop("method")
    return EpisodeOutput(tables, summary)


def plan(**config):
    return plan_campaign(METHODS, EPISODES, seed=7, config={"cycles": 40, **config})


def deterministic_files(out: Path) -> dict[str, bytes]:
    """Every results file that must reproduce, by relative path."""
    files = {}
    for path in sorted(out.rglob("*")):
        rel = path.relative_to(out).as_posix()
        if path.is_file() and not rel.startswith(".") and not results.is_wall_clock(rel):
            files[rel] = path.read_bytes()
    return files


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    result = run_campaign(synthetic_episode, plan(), out, workers=2, manifest=MANIFEST, progress=False)
    assert len(result.done) == len(METHODS) * EPISODES and not result.failed
    return out


def test_reference_layout(reference):
    files = deterministic_files(reference)
    assert "manifest.json" in files and "episodes.parquet" in files
    for m in METHODS:
        for e in range(EPISODES):
            for table in ("cycles", "rounds"):
                assert f"{table}/method={m}/episode={e:05d}/part-0.parquet" in files
            assert f"summaries/method={m}/episode={e:05d}.json" in files
            assert (reference / "timings" / f"method={m}" / f"episode={e:05d}" / "part-0.parquet").is_file()
    assert not any(k.startswith("failures/") for k in files)
    assert not list((reference).glob(".staging/*"))
    episodes = results.read_episodes(reference)
    assert list(episodes.columns) == ["method", "episode", "seed", "cycles", "mean_fatigue", "products", "label"]
    assert len(episodes) == 12 and (episodes["cycles"] == 40).all()
    # common random numbers: both methods see the same seed in the same episode
    assert episodes.groupby("episode")["seed"].nunique().eq(1).all()
    assert episodes["seed"].tolist()[:EPISODES] == [episode_seed(7, e) for e in range(EPISODES)]
    manifest = results.read_manifest(reference)
    assert manifest["methods"] == METHODS and len(manifest["episodes"]) == 12
    assert manifest["packages"]["pyarrow"] == pa.__version__ and manifest["command"] == ["test"]


def test_one_worker_writes_the_same_bytes(reference, tmp_path):
    run_campaign(synthetic_episode, plan(), tmp_path, workers=1, manifest=MANIFEST, progress=False)
    assert deterministic_files(tmp_path) == deterministic_files(reference)


def test_dask_writes_the_same_bytes_and_survives_a_dying_worker(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    import dask

    # No retries of a task that killed its worker, to keep the test short (Dask's default is 3).
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
        ) as cluster,
    ):
        first = run_campaign(
            synthetic_episode,
            plan(actions={"paper/1": "exit", "baseline/3": "raise"}),
            tmp_path,
            scheduler=cluster.scheduler_address,
            manifest=MANIFEST,
            progress=False,
        )
        assert len(first.done) == 10
        assert {(f.method, f.episode, f.kind) for f in first.failed} == {
            ("paper", 1, "worker died"),
            ("baseline", 3, "exception"),
        }
        assert "KilledWorker" in next(f.error for f in first.failed if f.kind == "worker died")
        second = run_campaign(
            synthetic_episode, plan(), tmp_path, scheduler=cluster.scheduler_address, manifest=MANIFEST, progress=False
        )
    assert len(second.done) == 2 and len(second.skipped) == 10
    assert deterministic_files(tmp_path) == deterministic_files(reference)


def test_dask_refuses_multithreaded_workers(tmp_path):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
        pytest.raises(CampaignError, match="--nthreads 1"),
    ):
        run_campaign(synthetic_episode, plan(), tmp_path, scheduler=client, progress=False)
    assert not list(tmp_path.glob("summaries/*/*"))


def test_failing_episodes_fail_alone_and_a_rerun_finishes_them(reference, tmp_path):
    actions = {"baseline/2": "exit", "paper/3": "raise", "baseline/4": "segv"}
    result = run_campaign(
        synthetic_episode, plan(actions=actions), tmp_path, workers=2, manifest=MANIFEST, progress=False
    )
    failed = {(f.method, f.episode): f for f in result.failed}
    assert set(failed) == {("baseline", 2), ("paper", 3), ("baseline", 4)}
    assert len(result.done) == 9
    assert failed["baseline", 2].kind == "worker died" and "exit code 3" in failed["baseline", 2].error
    assert failed["baseline", 4].kind == "worker died" and "SIGSEGV" in failed["baseline", 4].error
    assert failed["paper", 3].kind == "exception"
    assert "ValueError: synthetic failure in paper/episode=00003" in failed["paper", 3].error
    assert "synthetic_episode" in failed["paper", 3].traceback
    assert {(f.method, f.episode) for f in results.read_failures(tmp_path)} == set(failed)
    cycles = results.read_table(tmp_path, "cycles")
    assert len(cycles.groupby(["method", "episode"])) == 9 and len(cycles) == 9 * 40

    again = run_campaign(synthetic_episode, plan(), tmp_path, workers=2, manifest=MANIFEST, progress=False)
    assert {s.key for s in again.done} == set(failed) and len(again.skipped) == 9 and not again.failed
    assert results.read_failures(tmp_path) == [] and not list(tmp_path.glob("failures/*/*"))
    assert deterministic_files(tmp_path) == deterministic_files(reference)


def _campaign_subprocess(out: Path, sigint: str = "default") -> subprocess.Popen:
    """The reference campaign, slowed down, in its own process group (as a terminal runs a command). ``sigint``:
    the child's SIGINT disposition, set by the child itself, since it would otherwise inherit this process's:
    "default" is Python's handler (Ctrl-C raises KeyboardInterrupt), as in a shell's foreground; "ignored" is
    how a non-interactive shell starts its background jobs (``nohup ... &``), where Python installs no handler."""
    disposition = {"default": "signal.default_int_handler", "ignored": "signal.SIG_IGN"}[sigint]
    script = textwrap.dedent(f"""
        import signal
        import sys
        signal.signal(signal.SIGINT, {disposition})
        sys.path.insert(0, {str(HERE)!r})
        from test_campaign import MANIFEST, plan, synthetic_episode
        from fatigue_auction.validation.campaign.engine import CampaignInterrupted, run_campaign
        try:
            run_campaign(synthetic_episode, plan(sleep=0.3), {str(out)!r}, workers=2, manifest=MANIFEST)
        except CampaignInterrupted as exc:
            print(exc)
            sys.exit(128 + exc.signum)  # as fatigue-auction run does
    """)
    return subprocess.Popen(
        [sys.executable, "-c", script],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_episodes(out: Path, proc: subprocess.Popen, n: int) -> None:
    deadline = time.monotonic() + 30
    while len(list(out.glob("summaries/*/*.json"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the campaign did not get going"
        time.sleep(0.02)


def _assert_only_whole_episodes(out: Path) -> int:
    done = {key for key, _ in results._partition_keys(out / "summaries", ".json")}
    for table in ("cycles", "rounds", "timings"):
        on_disk = {key for key, _ in results._partition_keys(out / table)}
        assert on_disk <= done  # no episode file without its summary
    for table in ("cycles", "rounds"):
        frame = results.read_table(out, table)  # would warn on a damaged file
        assert not frame.attrs["skipped"] and frame.groupby(["method", "episode"]).ngroups == len(done)
    return len(done)


def test_killed_campaign_resumes_without_duplicates(reference, tmp_path):
    proc = _campaign_subprocess(tmp_path)
    _wait_for_episodes(tmp_path, proc, 2)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, with no chance to clean up
    proc.wait()
    finished = _assert_only_whole_episodes(tmp_path)
    assert 2 <= finished < 12

    result = run_campaign(synthetic_episode, plan(), tmp_path, workers=2, manifest=MANIFEST, progress=False)
    assert len(result.skipped) == finished and len(result.done) == 12 - finished
    assert not list(tmp_path.glob(".staging/*"))
    assert deterministic_files(tmp_path) == deterministic_files(reference)


def test_ctrl_c_keeps_whole_episodes_and_stops_the_workers(reference, tmp_path):
    proc = _campaign_subprocess(tmp_path)
    _wait_for_episodes(tmp_path, proc, 2)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group gets it
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stdout and "Traceback" not in stderr
    with pytest.raises(ProcessLookupError):  # no worker outlived the driver
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            os.killpg(proc.pid, 0)
            time.sleep(0.05)
    finished = _assert_only_whole_episodes(tmp_path)
    assert finished < 12
    assert len(results.read_episodes(tmp_path)) == finished  # episodes.parquet was rebuilt on the way out
    assert not list(tmp_path.glob(".staging/*"))

    result = run_campaign(synthetic_episode, plan(), tmp_path, workers=2, manifest=MANIFEST, progress=False)
    assert len(result.done) == 12 - finished
    assert deterministic_files(tmp_path) == deterministic_files(reference)


@pytest.mark.parametrize("target", ["driver", "group"])
def test_with_sigint_ignored_ctrl_c_does_nothing_and_sigterm_stops_it_cleanly(reference, tmp_path, target):
    proc = _campaign_subprocess(tmp_path, sigint="ignored")
    _wait_for_episodes(tmp_path, proc, 2)
    os.killpg(proc.pid, signal.SIGINT)  # ignored, as the shell that started it meant
    _wait_for_episodes(tmp_path, proc, 4)  # it carries on
    assert proc.poll() is None
    if target == "driver":
        os.kill(proc.pid, signal.SIGTERM)  # kill PID
    else:
        os.killpg(proc.pid, signal.SIGTERM)  # a service manager stopping the whole group: workers die at once
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "stopped by SIGTERM" in stdout and "Traceback" not in stderr
    with pytest.raises(ProcessLookupError):  # no worker outlived the driver
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            os.killpg(proc.pid, 0)
            time.sleep(0.05)
    finished = _assert_only_whole_episodes(tmp_path)
    assert 4 <= finished < 12
    assert len(results.read_episodes(tmp_path)) == finished  # episodes.parquet was rebuilt on the way out
    assert not list(tmp_path.glob(".staging/*"))

    result = run_campaign(synthetic_episode, plan(), tmp_path, workers=2, manifest=MANIFEST, progress=False)
    assert len(result.done) == 12 - finished
    assert deterministic_files(tmp_path) == deterministic_files(reference)


def test_a_callers_own_sigterm_handler_is_left_alone(tmp_path):
    calls = []
    previous = signal.signal(signal.SIGTERM, lambda *args: calls.append(args))
    try:
        run_campaign(synthetic_episode, plan()[:1], tmp_path, workers=1, manifest=MANIFEST, progress=False)
        os.kill(os.getpid(), signal.SIGTERM)
        assert len(calls) == 1 and signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_bad_campaigns_fail_before_any_work(tmp_path):
    specs = plan()
    with pytest.raises(CampaignError, match="module-level"):
        run_campaign(lambda spec: None, specs, tmp_path, progress=False)
    with pytest.raises(CampaignError, match="baseline/episode=00000 is listed twice"):
        run_campaign(synthetic_episode, specs + specs[:1], tmp_path, progress=False)
    with pytest.raises(CampaignError, match="method 'a/b'"):
        run_campaign(synthetic_episode, [EpisodeSpec("a/b", 0, 1)], tmp_path, progress=False)
    with pytest.raises(CampaignError, match="listed twice"):
        plan_campaign(["paper", "paper"], 2, seed=1)
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_a_different_campaign_cannot_share_a_directory(reference, tmp_path):
    run_campaign(synthetic_episode, plan()[:2], tmp_path, workers=1, manifest=MANIFEST, progress=False)
    other = Manifest(scenario={"auction": {"w3": 0.6}}, options={"cycles": 40}, command=["test"])
    with pytest.raises(results.ResultsError, match=r"scenario\.auction\.w3' \(0\.5 there, 0\.6 now\)"):
        run_campaign(synthetic_episode, plan(), tmp_path, workers=1, manifest=other, progress=False)
    # the same campaign extended is fine
    extended = run_campaign(synthetic_episode, plan(), tmp_path, workers=1, manifest=MANIFEST, progress=False)
    assert len(extended.skipped) == 2 and len(extended.done) == 10


def test_invalid_output_is_a_failure(tmp_path):
    result = run_campaign(bad_output_episode, plan()[:2], tmp_path, workers=1, progress=False)
    assert [f.kind for f in result.failed] == ["invalid output"] * 2
    assert "reserved column 'episode'" in result.failed[0].error


def bad_output_episode(spec: EpisodeSpec) -> EpisodeOutput:
    return EpisodeOutput({"cycles": pa.table({"episode": [spec.episode]})}, {"cycles": 1})


def test_progress_bar_stays_off_without_a_terminal(tmp_path, capfd):
    run_campaign(synthetic_episode, plan()[:2], tmp_path, workers=1, progress=True)
    assert capfd.readouterr().err == ""


def test_seeds_are_independent_of_the_method_and_distinct_per_episode():
    seeds = [episode_seed(7, e) for e in range(1000)]
    assert len(set(seeds)) == 1000 and all(0 <= s < 2**63 for s in seeds)
    assert episode_seed(7, 3) == episode_seed(7, 3) != episode_seed(8, 3)
    specs = plan_campaign(["a", "b"], 3, seed=7, first_episode=10)
    assert [(s.method, s.episode) for s in specs] == [("a", 10), ("b", 10), ("a", 11), ("b", 11), ("a", 12), ("b", 12)]
    assert specs[0].seed == specs[1].seed == episode_seed(7, 10)


@pytest.mark.parametrize(
    ("signum", "said"), [(signal.SIGINT, "interrupted: "), (signal.SIGTERM, "stopped by SIGTERM: ")]
)
def test_run_exits_with_128_plus_the_signal_that_stopped_it(monkeypatch, tmp_path, capsys, signum, said):
    from fatigue_auction.validation.campaign import engine, start
    from fatigue_auction.validation.cli.main import main

    def stopped(*args, **kwargs):
        raise engine.CampaignInterrupted(engine.CampaignResult(tmp_path), signum)

    monkeypatch.setattr(start, "start_campaign", stopped)
    assert main(["run", "--out", str(tmp_path), "--no-progress"]) == 128 + signum
    assert said in capsys.readouterr().err
