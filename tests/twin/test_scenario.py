"""The scenario loader: defaults from paper.toml, user files laid over them, errors that name the key."""

import re
from dataclasses import dataclass

import pytest

from fatigue_auction.twin.scenario import ScenarioError, build, load_scenario, require
from fatigue_auction.validation.cli.main import main


@dataclass(frozen=True)
class Weights:
    w1: float
    w2: float
    w3: float
    w4: float
    # the [auction] section's round window (twin/round_window.py), not weights
    window: int = 0
    window_scope: str = "cell"

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w3", "w4"):
            require(getattr(self, name) >= 0, name, "must be >= 0")


def write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_paper_defaults_are_table_1():
    w = load_scenario().section("auction", Weights)
    assert (w.w1, w.w2, w.w3, w.w4) == (0.6, 0.4, 0.5, 0.5)


def test_user_file_overrides_one_key_and_keeps_the_rest(tmp_path):
    s = load_scenario(write(tmp_path, "[auction]\nw1 = 0.7\n"))
    w = s.section("auction", Weights)
    assert (w.w1, w.w2) == (0.7, 0.4)
    assert s.data["episode"]["frequency_hz"] == 10.0


def test_integer_accepted_for_a_number(tmp_path):
    s = load_scenario(write(tmp_path, "[episode]\nfrequency_hz = 20\n"))
    assert s.data["episode"]["frequency_hz"] == 20


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[auction]\nw9 = 1.0\n", "unknown key 'auction.w9'"),
        ("[auctoin]\nw1 = 1.0\n", "unknown key 'auctoin'"),
        ("[auction]\nw1 = 'high'\n", "key 'auction.w1' must be a number"),
        ("[auction]\nw1 = true\n", "key 'auction.w1' must be a number"),
        ("[auction\nw1 = 1\n", "not valid TOML"),
    ],
)
def test_bad_keys_are_named_with_the_file(tmp_path, text, needle):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert needle in str(info.value)
    assert str(path) in str(info.value)


def test_impossible_value_names_the_key(tmp_path):
    s = load_scenario(write(tmp_path, "[auction]\nw2 = -0.1\n"))
    with pytest.raises(ScenarioError, match=r"auction\.w2: must be >= 0"):
        s.section("auction", Weights)


def test_build_rejects_missing_and_mistyped_fields():
    with pytest.raises(ScenarioError, match=r"x\.w4: missing"):
        build(Weights, {"w1": 1, "w2": 1, "w3": 1}, "x")
    with pytest.raises(ScenarioError, match=r"x\.w1: must be a number"):
        build(Weights, {"w1": "a", "w2": 1, "w3": 1, "w4": 1}, "x")


def test_dotted_overrides():
    s = load_scenario().with_overrides({"auction.w3": 0.55})
    assert s.section("auction", Weights).w3 == 0.55
    with pytest.raises(ScenarioError, match=r"unknown key 'auction\.w5'"):
        load_scenario().with_overrides({"auction.w5": 1.0})


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_cli_scenario_command(tmp_path, capsys):
    assert main(["scenario"]) == 0
    assert '"w1": 0.6' in capsys.readouterr().out
    assert main(["scenario", str(write(tmp_path, "[auction]\nbad = 1\n"))]) == 2
    assert "unknown key 'auction.bad'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "old, new", [("cell.operator_starts", "cell.human_starts"), ("cell.operator", "cell.human_body")]
)
def test_a_renamed_key_names_its_new_name(old, new):
    value = ["packaging"] if old.endswith("starts") else {"stride": 1.4}
    with pytest.raises(
        ScenarioError, match=rf"override: unknown key '{re.escape(old)}'; renamed to '{re.escape(new)}'"
    ):
        load_scenario().with_overrides({old: value})


def test_a_bare_name_loads_a_bundled_scenario():
    two = load_scenario("cell_2x2")
    assert two.data["agents"] == {**load_scenario().data["agents"], "robots": 2, "humans": 2}
    assert two.data["cell"]["human_starts"] == ["material_delivery", "packaging"]
    with pytest.raises(ScenarioError, match=r"nowhere: no such bundled scenario \(bundled: [^)]*cell_2x2[^)]*\)"):
        load_scenario("nowhere")
