"""Per-person fatigue parameters: the spread's draws (log-normal, mean 1), its checks, and the units it opens."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.twin.episode_config import EpisodeOptions
from fatigue_auction.twin.fatigue_setup import human_fatigue, preflight, spread_names
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.scenario_check import check_scenario
from fatigue_auction.twin.spread import ParameterSpread

# Frey-Law 2012 Table 1 and Looft 2018 (the shared reference notes), s^-1: the 3CC-r presets.
SHOULDER = {"F": 0.01820, "R": 0.00168, "r": 15.0}
TRUNK = {"F": 0.00755, "R": 0.00075, "r": 15.0}
EFFECTIVE = ("F_effective", "R_effective", "r_effective")


def test_multipliers_have_mean_one_and_the_given_cv():
    spread = ParameterSpread(cv=0.3)
    draws = spread.multipliers(11, 40000, ["F", "R"])
    m = np.array([[d["F"], d["R"]] for d in draws])
    # mean 1 and CV 0.3: the sample mean within 4 standard errors (0.3 / sqrt(40000) = 0.0015)
    assert np.all(np.abs(m.mean(axis=0) - 1.0) < 4 * 0.3 / math.sqrt(40000))
    assert np.all(np.abs(m.std(axis=0) / m.mean(axis=0) - 0.3) < 0.01)
    # ln m is normal with variance ln(1 + cv^2) and mean -sigma^2 / 2 (mean-1 form, not median-1)
    s2 = math.log1p(0.09)
    assert np.allclose(np.log(m).var(axis=0), s2, rtol=0.03)
    assert np.allclose(np.log(m).mean(axis=0), -s2 / 2, atol=4 * math.sqrt(s2 / 40000))
    # the two parameters are drawn independently
    assert abs(np.corrcoef(m.T)[0, 1]) < 0.02
    # the same seed draws the same (a human's draws do not depend on how many follow); another seed others
    assert spread.multipliers(11, 3, ["F", "R"]) == draws[:3]
    assert spread.multipliers(12, 3, ["F", "R"]) != draws[:3]


def test_no_spread_draws_nothing_and_quantiles_are_analytic():
    assert ParameterSpread().multipliers(5, 2, ["F", "R"]) == [{"F": 1.0, "R": 1.0}] * 2
    spread = ParameterSpread(cv=0.2)
    s = math.sqrt(math.log(1.04))
    assert spread.quantile(0.5) == pytest.approx(math.exp(-s * s / 2), rel=1e-12)
    # 1.6448536... is the standard normal's 95 % quantile
    assert spread.quantile(0.95) == pytest.approx(math.exp(1.6448536269514722 * s - s * s / 2), rel=1e-12)
    assert spread.quantile(0.05) * spread.quantile(0.95) == pytest.approx(math.exp(-s * s), rel=1e-12)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"human.parameter_spread.cv": -0.1}, r"human\.parameter_spread\.cv: must be in \[0, 1\]"),
        ({"human.parameter_spread.cv": 1.5}, r"human\.parameter_spread\.cv: must be in \[0, 1\]"),
        ({"human.parameter_spread.parameters": ["F", "F"]}, r"human\.parameter_spread\.parameters: must name"),
        (
            {"human.parameter_spread": {"cv": 0.2, "parameters": ["F", "Q"]}},
            r"human\.parameter_spread\.parameters: 'Q' not a parameter model '3ccr' can spread",
        ),
        # the start and the rate scale are the scenario's own
        (
            {"human.parameter_spread": {"cv": 0.2, "parameters": ["fatigue_offset"]}},
            r"human\.parameter_spread\.parameters: 'fatigue_offset'",
        ),
    ],
)
def test_bad_spreads_are_refused_naming_the_key(override, match):
    with pytest.raises(ScenarioError, match=match):
        check_scenario(load_scenario().with_overrides(override))


def test_unknown_keys_of_the_spread_are_refused():
    with pytest.raises(ScenarioError, match=r"unknown key 'human\.parameter_spread\.sd'"):
        load_scenario().with_overrides({"human.parameter_spread": {"sd": 0.2}})


def test_a_third_party_fmu_must_name_its_parameters_and_have_them():
    scenario = load_scenario().with_overrides({"human.parameter_spread.cv": 0.2})
    linear = str(fmu_path("linear"))
    with pytest.raises(ScenarioError, match=r"human\.parameter_spread\.parameters: a third-party FMU"):
        spread_names(scenario, linear)
    named = scenario.with_overrides({"human.parameter_spread.parameters": ["kk"]})
    options = {"fatigue_fmu": linear, "fmu_map": "load=TL,fatigue=fatigue"}
    with pytest.raises(ScenarioError, match=r"human\.parameter_spread\.parameters: linear.*'kk'"):
        preflight(named, options)
    preflight(scenario.with_overrides({"human.parameter_spread.parameters": ["k"]}), options)


def test_the_drawn_unit_runs_with_the_presets_times_the_draws():
    scenario = load_scenario()
    draws = {"F": 1.7, "R": 0.6, "r": 1.1}
    op = human_fatigue(scenario, ["shoulder", "trunk"], 0.2, None, None, False, "h0", multipliers=draws)
    try:
        for region, preset in (("shoulder", SHOULDER), ("trunk", TRUNK)):
            got = op.units[region].values(EFFECTIVE)
            assert got == pytest.approx({f"{p}_effective": draws[p] * preset[p] for p in preset}, rel=1e-12)
    finally:
        op.close()
    # rate_scale still multiplies F on top of the draw; a partial draw keeps the preset's others
    scaled = scenario.with_overrides({"fatigue.rate_scale": 2.0})
    op = human_fatigue(scaled, ["trunk"], 0.2, None, None, False, "h0", multipliers={"R": 0.5})
    try:
        got = op.units["trunk"].values(EFFECTIVE)
        assert got == pytest.approx({"F_effective": 2 * 0.00755, "R_effective": 0.5 * 0.00075, "r_effective": 15})
    finally:
        op.close()


def test_draws_of_one_give_the_nominal_trajectory_exactly():
    scenario = load_scenario()
    nominal = human_fatigue(scenario, ["shoulder"], 0.2, None, None, False, "a")
    ones = human_fatigue(scenario, ["shoulder"], 0.2, None, None, False, "b", multipliers=dict.fromkeys("FRr", 1.0))
    faster = human_fatigue(scenario, ["shoulder"], 0.2, None, None, False, "c", multipliers={"F": 1.5})
    try:
        for load in (0.3,) * 300 + (0.0,) * 300:
            for op in (nominal, ones, faster):
                op.set_loads({"shoulder": load})
                op.step(0.1)
            assert ones.fatigue == nominal.fatigue
        # F 1.5 times the preset's: more tired after the same work and rest
        assert faster.fatigue > nominal.fatigue + 0.01
    finally:
        for op in (nominal, ones, faster):
            op.close()


def test_an_episode_draws_per_human_from_its_seed():
    scenario = load_scenario("cell_2x2").with_overrides({"human.parameter_spread.cv": 0.25})
    drawn = {}
    for seed in (4, 5):
        ep = Episode(scenario, EpisodeOptions(method="paper", seed=seed, cycles=2, oracle="off"))
        ep.run()
        drawn[seed] = ep.parameter_draws
        assert ep.parameter_draws == ParameterSpread(cv=0.25).multipliers(seed, 2, ["F", "R", "r"])
    assert drawn[4] != drawn[5] and drawn[4][0] != drawn[4][1]


def test_the_manifest_records_the_draws(tmp_path, monkeypatch):
    from fatigue_auction.validation.campaign.start import start_campaign

    monkeypatch.setenv("FATIGUE_AUCTION_PSEUDONYM_KEY", "00" * 16)
    scenario = load_scenario().with_overrides({"human.parameter_spread.cv": 0.1})
    start_campaign(scenario, ["baseline"], 2, 1, tmp_path, {"cycles": 2, "oracle": "off"}, workers=1, progress=False)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    seeds = {e["seed"] for e in manifest["episodes"]}
    assert set(manifest["parameter_draws"]) == {str(s) for s in seeds} and len(seeds) == 2
    for seed in seeds:
        record = manifest["parameter_draws"][str(seed)]
        assert record["cv"] == 0.1 and record["humans"] == ParameterSpread(cv=0.1).multipliers(seed, 1, ["F", "R", "r"])
