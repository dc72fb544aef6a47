"""The fatigue shield in the co-simulation: shielded episodes keep every human at or below threshold - margin,
the unshielded ones in the same window do not, and every intervention is logged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.fmus.build import fmu_path
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.methods import check_method, check_methods
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.shield import ShieldConfig, split_method
from fatigue_auction.validation.campaign.episode import episode_output

KEY = bytes(range(32))
# A low threshold, so that the shield binds within minutes of a shift (the humans start at 0.2).
THRESHOLD, MARGIN = 0.27, 0.01
SHIFT = load_scenario("shift").with_overrides({"shield.threshold": THRESHOLD})
CYCLES = 3000  # 5 minutes


def run(method: str, scenario=SHIFT, cycles: int = CYCLES, seed: int = 1, **options):
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, **options))
    log = ep.run()
    return ep, log, episode_output(log, ep.h, scenario, KEY)


def peak_fatigue(log) -> float:
    return max(float(np.nanmax(v)) for k, v in log.fatigue_columns.items() if k.endswith("_fatigue"))


@pytest.fixture(scope="module")
def unshielded():
    return run("paper")


@pytest.mark.parametrize(
    "method, mode",
    [
        ("paper+shield", "lookahead"),
        ("paper+shield", "certified"),
        ("threshold+shield", "lookahead"),
        ("exact+shield", "certified"),
    ],
)
def test_shielded_humans_stay_at_or_below_the_limit(unshielded, method, mode):
    scenario = SHIFT.with_overrides({"shield.mode": mode})
    ep, log, out = run(method, scenario)
    assert ep.shield is not None and ep.shield.limit == pytest.approx(THRESHOLD - MARGIN)
    # Not vacuous: without the shield the same window takes a human past the threshold.
    assert peak_fatigue(unshielded[1]) > THRESHOLD + 0.01
    assert peak_fatigue(log) <= THRESHOLD - MARGIN + 1e-4  # (the look-ahead steps at h like the episode)
    s = out.summary
    assert s["human_proposals"] > 0 and s["interventions"] > 0 and s["proposals_refused"] > 0
    assert s["intervention_rate_pct"] == pytest.approx(100.0 * s["interventions"] / s["human_proposals"])
    p = log.proposal_rows
    # A refused bundle is never given; an admitted one may still be displaced by the shielded allocation.
    assert all(i for a, i in zip(p["admissible"], p["intervened"], strict=True) if not a)
    assert all(pk <= ep.shield.limit for pk, a in zip(p["peak"], p["admissible"], strict=True) if a)
    assert all(pk > ep.shield.limit for pk, a in zip(p["peak"], p["admissible"], strict=True) if not a)
    # The humans still work: the robots do not take everything.
    assert sum(1 for a in log.task_rows["agent"] if a == "human") > 0
    assert out.tables["proposals"].num_rows == len(p["cycle"])


def test_the_certified_bound_lies_above_the_look_ahead():
    """On the same rounds (the first one of a shift, the humans fresh) the proven bound is at or above the FMU's
    own look-ahead peak for every bundle."""
    scenario = SHIFT.with_overrides({"shield.threshold": 0.99})
    ep = Episode(scenario, EpisodeOptions(method="paper+shield", seed=3, cycles=400))
    ep.run()
    ep._open()
    try:
        human = next(iter(ep.humans))
        plans = [
            [(w, {"shoulder": tl, "trunk": tl / 2}, d)]
            for w in (0.0, 5.0)
            for tl in (0.1, 0.3, 0.5)
            for d in (10.0, 45.0)
        ]
        look = ep.shield.peaks(ep.humans[human], plans)
        ep.shield.config = ShieldConfig(True, 0.99, 0.0, "certified")
        bound = ep.shield.peaks(ep.humans[human], plans)
        assert all(b >= x - 1e-9 for b, x in zip(bound, look, strict=True))
        assert max(b - x for b, x in zip(bound, look, strict=True)) < 0.01  # and close to it: the fast-controller limit
    finally:
        ep.close()


def test_without_the_shield_nothing_is_proposed(unshielded):
    ep, log, out = unshielded
    assert ep.shield is None and log.proposal_rows["cycle"] == []
    assert out.summary["human_proposals"] == 0 and math.isnan(out.summary["intervention_rate_pct"])


def test_the_scenario_can_turn_the_shield_on_for_any_method():
    ep, log, out = run("paper", SHIFT.with_overrides({"shield.enabled": True}), cycles=1500)
    assert ep.shield is not None and peak_fatigue(log) <= THRESHOLD - MARGIN + 1e-4
    assert out.summary["human_proposals"] > 0


def test_the_certified_mode_needs_the_3ccr_fmu():
    scenario = SHIFT.with_overrides({"shield.mode": "certified"})
    with pytest.raises(ValueError, match=r"certified.*3CC-r.*linear"):
        run(
            "paper+shield",
            scenario,
            cycles=3000,
            fatigue_fmu=str(fmu_path("linear")),
            fmu_map="load=TL,fatigue=fatigue",
        )


def test_method_names_and_the_shield_section_are_checked():
    assert split_method("paper+shield") == ("paper", True) and split_method("paper") == ("paper", False)
    check_method("local_search+shield")
    for bad in ("greedy+shield", "paper+shieldx", "+shield"):
        with pytest.raises(ValueError, match=r"unknown method .*each also with \+shield"):
            check_method(bad)
    with pytest.raises(ValueError, match="unknown method"):
        EpisodeOptions(method="fast+shield")
    check_methods(["paper", "baseline+shield"])
    with pytest.raises(ValueError, match="no method given"):
        check_methods([])
    with pytest.raises(ValueError, match="unknown method 'greedy'"):
        check_methods(["paper", "greedy"])
    for key, value, message in (
        ("shield.threshold", 1.5, "threshold"),
        ("shield.threshold", "blue", "threshold"),
        ("shield.margin", -0.1, "margin"),
        ("shield.mode", "guess", "mode"),
    ):
        with pytest.raises(ScenarioError, match=f"shield.{message}"):
            SHIFT.with_overrides({key: value}).section("shield", ShieldConfig)
    # "red" is the semaphore's red_min; a number is the threshold itself (a word default takes a number)
    assert load_scenario("shift").section("shield", ShieldConfig).limit(0.40) == pytest.approx(0.39)
    assert SHIFT.section("shield", ShieldConfig).threshold_value(0.40) == THRESHOLD


def test_the_event_engine_runs_the_shielded_episode_of_the_step_loop():
    from fatigue_auction.validation.campaign.results import is_wall_clock

    tables = {}
    for engine in ("step", "event"):
        _, _, out = run("paper+shield", SHIFT, cycles=2400, cadence="event", engine=engine)
        tables[engine] = {n: t for n, t in out.tables.items() if not is_wall_clock(f"{n}/part-0.parquet")}
    assert tables["step"]["proposals"].num_rows > 0
    assert [n for n in tables["step"] if not tables["step"][n].equals(tables["event"][n])] == []


def test_an_instance_subset_keeps_the_bids_it_names():
    inst = WDPInstance.from_bids(
        3, [(0, (0, 1), 2.0, 5.0), (1, (1,), 1.0, 2.0), (0, (2,), 1.5, 1.0, -1, (1,))], capacities=[10.0, 10.0]
    )
    sub = inst.subset(np.array([True, False, True]))
    assert [(b.agent, tuple(b.tasks), b.value, b.duration, tuple(b.partners)) for b in sub.bids()] == [
        (0, (0, 1), 2.0, 5.0, ()),
        (0, (2,), 1.5, 1.0, (1,)),
    ]
    assert sub.n_tasks == 3 and sub.capacities.tolist() == [10.0, 10.0] and sub.has_coalitions
    assert inst.subset(np.zeros(3, bool)).n_bids == 0
    with pytest.raises(ValueError, match="one flag per bid"):
        inst.subset(np.array([True]))
