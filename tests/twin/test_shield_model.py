"""The model the shield and the bids judge a human by under a parameter spread: nominal or conservative, its
own state stepped beside the human's (the event engine's spans included)."""

from __future__ import annotations

import pytest

from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.twin.fatigue_setup import human_fatigue, worse_when
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.scenario_check import check_scenario
from fatigue_auction.twin.shield import ShieldConfig
from fatigue_auction.twin.spread import ParameterSpread
from fatigue_auction.validation.campaign.episode import episode_output
from fatigue_auction.validation.campaign.results import is_wall_clock

KEY = bytes(range(32))
EFFECTIVE = ("F_effective", "R_effective", "r_effective")
SHOULDER = {"F": 0.01820, "R": 0.00168, "r": 15.0}  # Frey-Law 2012, Looft 2018 (the reference notes)
# The shift cell, shielded at a limit the humans reach within minutes (so admissions decide).
SHIFT = load_scenario("shift").with_overrides({"shield.threshold": 0.27})


def _driven(ep, at_round):
    """The episode's tables, driven round by round (``Episode.rounds``: each round is decided by the method, as
    a Gymnasium environment's None decides it), calling ``at_round(ep)`` at each; and the number of rounds."""
    rounds, n = ep.rounds(), 0
    try:
        next(rounds)
        while True:
            at_round(ep)
            n += 1
            rounds.send(None)
    except StopIteration:
        pass
    tables = episode_output(ep.log, ep.h, ep.scenario, KEY).tables
    return {name: t for name, t in tables.items() if not is_wall_clock(f"{name}/part-0.parquet")}, n


def _episode(scenario, engine="event", method="paper+shield", seed=2, cycles=3000):
    return Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, cadence="event", engine=engine))


def test_the_conservative_model_takes_each_parameter_on_its_worse_side():
    spread = ParameterSpread(cv=0.2)
    config = load_scenario().with_overrides({"shield.model": "conservative"}).section("shield", ShieldConfig)
    factors = config.model_multipliers(spread, worse_when(load_scenario(), None, ["F", "R", "r"]))
    want = {"F": spread.quantile(0.95), "R": spread.quantile(0.05), "r": spread.quantile(0.05)}
    assert factors == pytest.approx(want, rel=1e-12)
    assert factors["F"] > 1.25 and factors["R"] < 0.75  # (cv 0.2: exp(+-1.645 sigma - sigma^2 / 2))
    # Each parameter on its side alone tires the person more than the nominal one, at work and after rest.
    scenario = load_scenario()
    nominal = human_fatigue(scenario, ["shoulder"], 0.2, None, None, False, "n")
    alone = {
        p: human_fatigue(scenario, ["shoulder"], 0.2, None, None, False, p, multipliers={p: factors[p]})
        for p in factors
    }
    try:
        # (an intermittent profile: 20 s at TL 0.2, 20 s of rest, 15 times)
        for _ in range(15):
            for load in (0.2, 0.0):
                for _ in range(200):
                    for op in (nominal, *alone.values()):
                        op.set_loads({"shoulder": load})
                        op.step(0.1)
                    for op in alone.values():
                        assert op.fatigue >= nominal.fatigue
        for p, op in alone.items():
            assert op.fatigue > nominal.fatigue + 1e-3, p
    finally:
        for op in (nominal, *alone.values()):
            op.close()


def test_the_models_run_with_their_own_parameters():
    scenario = SHIFT.with_overrides({"human.parameter_spread.cv": 0.3})
    for model in ("nominal", "conservative"):
        ep = _episode(scenario.with_overrides({"shield.model": model}))
        ep._open()
        try:
            spread = ParameterSpread(cv=0.3)
            want = (
                dict.fromkeys("FRr", 1.0)
                if model == "nominal"
                else {"F": spread.quantile(0.95), "R": spread.quantile(0.05), "r": spread.quantile(0.05)}
            )
            for i, human in ep.humans.items():
                drawn = ep.parameter_draws[ep.floor.agents[i].slot]
                unit, twin = human.units["shoulder"], ep.models[i].units["shoulder"]
                assert unit.values(EFFECTIVE) == pytest.approx(
                    {f"{p}_effective": drawn[p] * v for p, v in SHOULDER.items()}
                )
                assert twin.values(EFFECTIVE) == pytest.approx(
                    {f"{p}_effective": want[p] * v for p, v in SHOULDER.items()}
                )
                assert twin is not unit
        finally:
            ep.close()


def test_a_model_with_the_humans_parameters_stays_on_the_humans_trajectory(monkeypatch):
    """Draws of exactly 1 under an active spread: the model is a second set of units with the same parameters,
    so the episode must be the one without a spread, and the model's fatigue the human's at every round, in
    both engines (a model not stepped in a still span, or not given the human's loads, falls behind)."""
    plain = {engine: _driven(_episode(SHIFT, engine), lambda ep: None)[0] for engine in ("step", "event")}
    monkeypatch.setattr(
        ParameterSpread, "multipliers", lambda self, seed, humans, names: [dict.fromkeys(names, 1.0)] * humans
    )
    scenario = SHIFT.with_overrides({"human.parameter_spread.cv": 0.3})

    def same(ep):
        assert ep.models is not ep.humans
        assert {i: m.fatigue for i, m in ep.models.items()} == {i: h.fatigue for i, h in ep.humans.items()}

    for engine in ("step", "event"):
        ep = _episode(scenario, engine)
        tables, n = _driven(ep, same)
        assert n > 20
        assert [name for name in plain[engine] if not plain[engine][name].equals(tables[name])] == [], engine
        if engine == "event":
            assert ep.cycles_spanned > 0.2 * ep.cycles


def test_under_a_real_spread_the_model_keeps_its_own_state_and_the_engines_agree():
    scenario = SHIFT.with_overrides({"human.parameter_spread.cv": 0.3})
    apart = []
    step, _ = _driven(_episode(scenario, "step"), lambda ep: None)
    event, n = _driven(
        _episode(scenario, "event"),
        lambda ep: apart.append(any(ep.models[i].fatigue != h.fatigue for i, h in ep.humans.items())),
    )
    assert sum(apart) > 0.9 * n > 10  # the model predicts, it does not read the human's state
    assert [name for name in step if not step[name].equals(event[name])] == []


def test_a_conservative_model_of_a_third_party_fmu_is_refused_naming_the_key():
    scenario = load_scenario().with_overrides(
        {"human.parameter_spread": {"cv": 0.2, "parameters": ["k"]}, "shield.model": "conservative"}
    )
    options = EpisodeOptions(
        method="paper+shield", fatigue_fmu=str(fmu_path("linear")), fmu_map="load=TL,fatigue=fatigue"
    )
    with pytest.raises(ScenarioError, match=r"shield\.model: 'conservative' needs to know which way"):
        check_scenario(scenario, options)
    with pytest.raises(ScenarioError, match=r"shield\.model: must be one of .nominal., .conservative."):
        check_scenario(load_scenario().with_overrides({"shield.model": "oracle"}))
    with pytest.raises(ScenarioError, match=r"shield\.quantile: must be in \[0\.5, 1\)"):
        check_scenario(load_scenario().with_overrides({"shield.quantile": 1.0}))


ESTIMATED = SHIFT.with_overrides(
    {"human.parameter_spread.cv": 0.3, "shield.model": "estimated", "observation.rate_hz": 1.0}
)


def test_the_estimated_shield_gives_the_same_episode_in_both_engines():
    """The filters step and measure in a still span as cycle by cycle (the same noise, the same resampling)."""
    step, _ = _driven(_episode(ESTIMATED, "step"), lambda ep: None)
    ep = _episode(ESTIMATED, "event")
    event, _ = _driven(ep, lambda ep: None)
    assert ep.cycles_spanned > 0.2 * ep.cycles
    assert [name for name in step if not step[name].equals(event[name])] == []


def test_at_30_percent_spread_the_nominal_shield_breaks_the_limit_and_the_estimated_one_holds_it():
    """A seeded case (seed 2, 300 s of the shift cell, limit 0.26): the human's drawn parameters tire it faster
    than the table's, which the nominal model does not see; the filter learns it from the wearable."""
    peaks = {}
    for model in ("nominal", "estimated"):
        tables, _ = _driven(_episode(ESTIMATED.with_overrides({"shield.model": model})), lambda ep: None)
        peaks[model] = max(tables["cycles"].column("fatigue").to_pylist())
    assert peaks["nominal"] > 0.26 >= peaks["estimated"]


def test_the_estimated_shield_needs_a_wearable_and_the_3ccr_model():
    with pytest.raises(ScenarioError, match=r"observation\.rate_hz: the estimated shield needs a wearable"):
        check_scenario(ESTIMATED.with_overrides({"observation.rate_hz": 0.0}), EpisodeOptions(method="paper+shield"))
    with pytest.raises(ScenarioError, match=r"shield\.model: 'estimated' estimates the 3CC-r"):
        check_scenario(ESTIMATED.with_overrides({"fatigue.model": "ma"}), EpisodeOptions(method="paper+shield"))
    with pytest.raises(ScenarioError, match=r"shield\.model: 'estimated' checks a plan by its particles"):
        check_scenario(ESTIMATED.with_overrides({"shield.mode": "certified"}))
