"""Scenario validation before any episode: ``scenario``, ``run`` and ``sensitivity`` refuse every value an
episode would refuse, naming the file and the dotted key, and write nothing."""

from __future__ import annotations

import pytest

from fatigue_auction.twin.master import EpisodeOptions
from fatigue_auction.twin.scenario import ScenarioError
from fatigue_auction.twin.scenario_check import check_scenario

# (scenario text, the dotted key the message names, what it says)
BAD = {
    "negative frequency": ("[episode]\nfrequency_hz = -5.0\n", "episode.frequency_hz", "must be > 0"),
    "nan frequency": ("[episode]\nfrequency_hz = nan\n", "episode.frequency_hz", "must be > 0"),
    "no human": ("[agents]\nhumans = 0\n", "agents.humans", "at least one"),
    "negative stage": ("[workflow.tasks.pick]\nstage = -1\n", "workflow.tasks.pick.stage", "must be >= 0"),
    "unknown fatigue model": ('[fatigue]\nmodel = "nope"\n', "fatigue.model", "got 'nope'"),
    "zero oracle time limit": ("[oracle]\ntime_limit_s = 0.0\n", "oracle.time_limit_s", "must be > 0"),
    "two humans, one start": ("[agents]\nhumans = 2\n", "cell.human_starts", "agents.humans = 2"),
    "robot base in 2-D": ("[cell]\nrobot_bases = [[0.0, 0.0]]\n", "cell.robot_bases[0]", "3 entries, got 2"),
    "unknown robot station": (
        '[workflow.tasks.pick]\nrobot_station = "nowhere"\n',
        "workflow.tasks.pick.robot_station",
        "'nowhere' is not a robot station",
    ),
    "unknown human station": (
        '[workflow.tasks.packaging]\nhuman_station = "nowhere"\n',
        "workflow.tasks.packaging.human_station",
        "'nowhere' is not a human station",
    ),
}
COMMANDS = {
    "scenario": [],
    "run": ["--episodes", "1", "--cycles", "5", "--workers", "1", "--no-progress", "--no-report"],
    "sensitivity": ["--param", "w1", "--values", "0.6", "--runs", "1", "--cycles", "5", "--no-progress"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", BAD)
def test_bad_scenario_is_refused_before_any_episode(scenario_file, cli, tmp_path, command, case):
    text, key, says = BAD[case]
    path = scenario_file(text, "bad.toml")
    out = tmp_path / "out"
    argv = [command, path, *COMMANDS[command]] + (["--out", out] if command != "scenario" else [])
    code, stdout, stderr = cli(*argv)
    assert code == 2
    assert "bad.toml" in stderr and f"{key}: " in stderr and says in stderr
    assert stdout == ""
    assert not out.exists()  # no episode directory, no manifest, no sensitivity plan


def test_the_default_scenario_passes(paper, cli):
    check_scenario(paper)
    check_scenario(paper, EpisodeOptions(method="exact", cycles=10, cadence="event"))
    code, stdout, _ = cli("scenario")
    assert code == 0 and '"frequency_hz": 10.0' in stdout


def test_check_scenario_raises_with_the_source_and_the_key(paper):
    with pytest.raises(ScenarioError, match=r"^paper\+t: episode\.frequency_hz: must be > 0"):
        check_scenario(paper.with_overrides({"episode.frequency_hz": 0.0}, label="t"))


def test_a_third_party_fmu_replaces_the_fatigue_model_key(paper):
    # With --fatigue-fmu the project's model is not used, so its name is not checked (the FMU is, in preflight).
    bad_model = paper.with_overrides({"fatigue.model": "nope"})
    check_scenario(bad_model, EpisodeOptions(fatigue_fmu="/some/other.fmu", fmu_map="load=TL,fatigue=F"))
    with pytest.raises(ScenarioError, match=r"fatigue\.model"):
        check_scenario(bad_model)
