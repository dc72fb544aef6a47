"""The event engine against the fixed-step loop: the same episode files, bit for bit, and each of its
shortcuts caught when it is deliberately broken."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fatigue_auction.fmus.span import SpanStepper
from fatigue_auction.twin.cell.core import Cell
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import Workflow
from fatigue_auction.validation.campaign.episode import episode_output
from fatigue_auction.validation.campaign.results import is_wall_clock

KEY = bytes(range(32))
# The semaphore's green band ends where the fatigue hovers in these episodes, so that colours change inside
# still spans (a human working at a station): the spans' colour rule is then exercised, not only their length.
EDGY = {"semaphore.green_max": 0.235}
SCENARIOS = {name: load_scenario(name).with_overrides(EDGY) for name in ("paper", "cell_2x2", "cell_3x2", "shift")}
# Staggered rest breaks: their starts and ends are events the spans must stop at.
SCENARIOS["cell_2x2 with breaks"] = SCENARIOS["cell_2x2"].with_overrides(
    {"breaks.every_s": 50.0, "breaks.length_s": 15.0, "breaks.first_s": 20.0, "breaks.stagger_s": 7.0}
)


def run(scenario, engine: str, method: str = "paper", seed: int = 1, cycles: int = 1500, **options):
    ep = Episode(
        scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, cadence="event", engine=engine, **options)
    )
    log = ep.run()
    tables = episode_output(log, ep.h, scenario, KEY).tables
    return ep, {name: table for name, table in tables.items() if not is_wall_clock(f"{name}/part-0.parquet")}


def differences(a: dict, b: dict) -> list[str]:
    return [name for name in a if not a[name].equals(b[name])]


@pytest.mark.parametrize("name", list(SCENARIOS))
@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(method=st.sampled_from(["paper", "baseline", "local_search"]), seed=st.integers(0, 10_000))
def test_the_event_engine_writes_the_fixed_step_loops_files(name, method, seed):
    scenario = SCENARIOS[name]
    _, step = run(scenario, "step", method, seed)
    ep, event = run(scenario, "event", method, seed)
    assert differences(step, event) == []
    assert ep.cycles_spanned > 0.2 * ep.cycles  # it did cross still spans


@pytest.fixture(scope="module")
def reference():
    """The study cell's fixed-step episode, and the proof that it holds what the breaks need: colour changes
    in cycles without an auction of their own doing, completions and product releases."""
    _, tables = run(SCENARIOS["paper"], "step", cycles=2500)
    cycles = tables["cycles"].to_pandas()
    assert (cycles["semaphore"].diff().fillna(0) != 0).sum() >= 3
    assert tables["tasks"].num_rows >= 20
    return tables


def test_the_study_episode_is_the_same(reference):
    ep, event = run(SCENARIOS["paper"], "event", cycles=2500)
    assert differences(reference, event) == []
    assert ep.cycles_spanned > 0.4 * ep.cycles


def test_a_span_ended_one_step_late_is_caught(reference, monkeypatch):
    real = Workflow.first_release_cycle
    monkeypatch.setattr(
        Workflow, "first_release_cycle", lambda self, first, last, h: min(last, real(self, first, last, h) + 1)
    )
    _, event = run(SCENARIOS["paper"], "event", cycles=2500)
    assert "cycles" in differences(reference, event)


def test_a_missed_colour_change_is_caught(reference, monkeypatch):
    real = SpanStepper.__init__

    def colour_blind(self, units, green_max, red_min):  # the span never sees a colour change
        real(self, units, 2.0, 3.0)

    monkeypatch.setattr(SpanStepper, "__init__", colour_blind)
    _, event = run(SCENARIOS["paper"], "event", cycles=2500)
    assert "cycles" in differences(reference, event)


def test_a_skipped_completion_is_caught(reference, monkeypatch):
    real = Cell.still_steps_ahead

    def blind_to_timers(self, h, limit):  # still as before, but a dwell or a work ending does not end the span
        return limit if real(self, h, limit) > 0 or self._repeatable else 0

    monkeypatch.setattr(Cell, "still_steps_ahead", blind_to_timers)
    _, event = run(SCENARIOS["paper"], "event", cycles=2500)
    assert {"cycles", "tasks"} <= set(differences(reference, event))


def test_the_python_fmu_loop_gives_the_same_episode(reference, monkeypatch):
    """Units the compiled loop cannot drive are stepped in Python over a span, with the same result."""
    monkeypatch.setattr("fatigue_auction.fmus.span.compiled", lambda unit: False)
    ep, event = run(SCENARIOS["paper"], "event", cycles=2500)
    assert not ep._stepper.compiled
    assert differences(reference, event) == []


def test_the_event_engine_needs_the_event_cadence():
    with pytest.raises(ValueError, match="event cadence"):
        Episode(load_scenario(), EpisodeOptions(cadence="cycle", engine="event"))
    assert Episode(load_scenario(), EpisodeOptions(cadence="event")).engine == "event"
    assert Episode(load_scenario(), EpisodeOptions(cadence="cycle")).engine == "step"


def test_progress_is_reported_once_a_simulated_minute_across_spans():
    seen: list[float] = []
    ep = Episode(load_scenario(), EpisodeOptions(cycles=1900, cadence="event", oracle="off"))
    ep.run(progress=seen.append)
    assert ep.cycles_spanned > 0
    # Once per simulated minute (a span may carry a report past the minute's end) and at the end.
    assert len(seen) == 4 and seen[-1] == pytest.approx(190.0)
    assert all(60.0 * (k + 1) <= t < 60.0 * (k + 2) for k, t in enumerate(seen[:3]))


def test_run_command_takes_the_engine_and_refuses_it_without_the_event_cadence(tmp_path, capsys):
    from fatigue_auction.validation.campaign.results import read_table
    from fatigue_auction.validation.cli.main import main

    assert main(["run", "--engine", "event", "--out", str(tmp_path / "o")]) == 2  # the study's cadence: cycle
    assert "--engine event needs the event cadence" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    common = [
        "--episodes",
        "1",
        "--cycles",
        "600",
        "--methods",
        "paper",
        "--workers",
        "1",
        "--no-progress",
        "--no-report",
        "--cadence",
        "event",
    ]
    for engine in ("step", "event"):
        assert main(["run", *common, "--engine", engine, "--out", str(tmp_path / engine)]) == 0
    step, event = (read_table(tmp_path / e, "cycles") for e in ("step", "event"))
    assert step.equals(event)


@pytest.mark.parametrize(
    "options, compiled",
    [
        # a user's Co-Simulation FMU (here the project's 3CC-r built for FMI 3, given by path): the compiled loop
        ({"fatigue_fmu": "3ccr-fmi3", "fmu_map": "load=TL,fatigue=fatigue,rest=rest"}, True),
        # Model Exchange units integrate in Python: the span steps them in Python
        ({"fmi_interface": "me"}, False),
        # isolated units (each FMU in a child process, its load sent with each step): stepped in Python too
        ({"isolate_fmu": True}, False),
    ],
)
def test_other_fmus_and_interfaces_give_the_same_episode(options, compiled):
    from fatigue_auction.fmus.build import fmu_path

    if options.get("fatigue_fmu") == "3ccr-fmi3":
        options = {**options, "fatigue_fmu": str(fmu_path("3ccr", 3))}
    scenario = SCENARIOS["paper"]
    _, step = run(scenario, "step", cycles=1200, **options)
    ep, event = run(scenario, "event", cycles=1200, **options)
    assert ep._stepper.compiled is compiled and ep.cycles_spanned > 0
    assert differences(step, event) == []


def test_a_span_across_a_break_boundary_is_caught(monkeypatch):
    from fatigue_auction.twin.breaks import BreaksConfig

    scenario = SCENARIOS["cell_2x2 with breaks"]
    _, step = run(scenario, "step", cycles=1500)
    monkeypatch.setattr(BreaksConfig, "first_change_cycle", lambda self, human, first, last, h: last)
    _, event = run(scenario, "event", cycles=1500)
    assert "cycles" in differences(step, event)
