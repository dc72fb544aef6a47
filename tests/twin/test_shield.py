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
H = 0.1  # the shift's communication step


def run(method: str, scenario=SHIFT, cycles: int = CYCLES, seed: int = 1, **options):
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, **options))
    log = ep.run()
    return ep, log, episode_output(log, ep.h, scenario, KEY)


def peak_fatigue(log) -> float:
    return max(float(np.nanmax(v)) for k, v in log.fatigue_columns.items() if k.endswith("_fatigue"))


UNSHIELDED: dict[str, tuple] = {}  # per method, its unshielded run of the window (each made once)


def unshielded_run(method: str):
    if method not in UNSHIELDED:
        UNSHIELDED[method] = run(method)
    return UNSHIELDED[method]


@pytest.fixture(scope="module")
def unshielded():
    return unshielded_run("paper")


def refused_were_not_given(log) -> None:
    """No bundle the shield refused is given to its human: for an auction, no winner of the round (the
    decisions table, logged from the allocation itself) is the refused agent with the refused tasks; for a
    rule, which logs no decisions, no refused task is started by the refused agent in the round's cycle."""
    p, d, tasks = log.proposal_rows, log.decision_rows, log.task_rows
    refused = {
        (c, a, t) for c, a, t, ok in zip(p["cycle"], p["agent"], p["tasks"], p["admissible"], strict=True) if not ok
    }
    assert refused  # (not vacuous)
    if d["cycle"]:
        assert refused.isdisjoint(zip(d["cycle"], d["agent"], d["tasks"], strict=True))
    else:  # a rule's proposal is one task
        started = {
            (round(s / H), a, str(t))
            for s, t, a in zip(tasks["start_t"], tasks["task"], tasks["agent_id"], strict=True)
        }
        assert refused.isdisjoint(started)


@pytest.mark.parametrize("mode", ["lookahead", "certified"])
@pytest.mark.parametrize("method", ["paper", "threshold", "exact", "fastest"])
def test_shielded_humans_stay_at_or_below_the_limit(method, mode):
    """Every shielded episode keeps every human at or below the limit itself (no tolerance: the plan the shield
    checks is the one the master executes), where the same unshielded window passes the threshold."""
    scenario = SHIFT.with_overrides({"shield.mode": mode})
    ep, log, out = run(f"{method}+shield", scenario)
    assert ep.shield is not None and ep.shield.limit == pytest.approx(THRESHOLD - MARGIN)
    # Not vacuous: without the shield the same window takes a human past the threshold.
    assert peak_fatigue(unshielded_run(method)[1]) > THRESHOLD + 0.01
    assert peak_fatigue(log) <= ep.shield.limit
    s = out.summary
    assert s["limit_violation"] == 0 and s["time_above_limit_pct"] == 0.0  # the summary says so too
    assert unshielded_run(method)[2].summary["limit_violation"] == 1
    assert s["human_proposals"] > 0 and s["interventions"] > 0 and s["proposals_refused"] > 0
    assert s["intervention_rate_pct"] == pytest.approx(100.0 * s["interventions"] / s["human_proposals"])
    refused_were_not_given(log)
    # The humans still work: the robots do not take everything.
    assert sum(1 for a in log.task_rows["agent"] if a == "human") > 0
    assert out.tables["proposals"].num_rows == len(log.proposal_rows["cycle"])


def test_the_certified_bound_lies_above_the_look_ahead():
    """On the same plans, from the states of a shift's humans (fresh, then tired and mid-task after 4 minutes
    without the shield), the proven bound is at or above the FMU's own look-ahead peak for every plan, and close
    to it."""
    scenario = SHIFT.with_overrides({"shield.threshold": 0.99})
    ep = Episode(scenario, EpisodeOptions(method="paper+shield", seed=3, cycles=2400, engine="step"))
    ep._open()
    try:
        plans = [
            [(w, {"shoulder": tl, "trunk": tl / 2}, d)]
            for w in (0.0, 5.0)
            for tl in (0.1, 0.3, 0.5)
            for d in (10.0, 45.0)
        ] + [[(1.0, {"grip": 0.2}, 20.0), (3.0, {"elbow": 0.35, "grip": 0.17}, 30.0)]]
        gaps: dict[int, list[float]] = {0: [], 2400: []}
        for cycle in range(2401):
            if cycle in gaps:
                for human in ep.humans.values():
                    ep.shield.config = ShieldConfig(True, 0.99, 0.0, "lookahead", 600.0)
                    look = ep.shield.peaks(human, plans)
                    ep.shield.config = ShieldConfig(True, 0.99, 0.0, "certified", 600.0)
                    bound = ep.shield.peaks(human, plans)
                    assert all(b >= x for b, x in zip(bound, look, strict=True))
                    gaps[cycle] += [b - x for b, x in zip(bound, look, strict=True)]
            if cycle < 2400:
                ep._cycle(cycle)
        assert max(f.fatigue for f in ep.humans.values()) > THRESHOLD  # tired by then
        # and close to it (the fast-controller limit), a little less so for a tired muscle under a heavy load
        assert max(gaps[0]) < 0.01 and max(gaps[2400]) < 0.02
    finally:
        ep.close()


def test_without_the_shield_nothing_is_proposed(unshielded):
    ep, log, out = unshielded
    assert ep.shield is None and log.proposal_rows["cycle"] == []
    assert out.summary["human_proposals"] == 0 and math.isnan(out.summary["intervention_rate_pct"])


def test_the_scenario_can_turn_the_shield_on_for_any_method():
    ep, log, out = run("paper", SHIFT.with_overrides({"shield.enabled": True}), cycles=1500)
    assert ep.shield is not None and peak_fatigue(log) <= ep.shield.limit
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


@pytest.mark.parametrize("threshold, margin", [(0.2, 0.01), (0.21, 0.01), (0.25, 0.06)])
def test_a_limit_at_or_below_the_fatigue_offset_is_refused_before_any_episode(threshold, margin):
    """The humans start at (and the project's FMUs never fall below) human.fatigue_start = 0.2: a limit there or
    under it would refuse every human bid for good. The scenario check, the campaign's check and the episode
    refuse it, naming the key; without a shield it is no error."""
    from fatigue_auction.twin.scenario_check import check_scenario
    from fatigue_auction.validation.campaign.start import check_campaign

    scenario = SHIFT.with_overrides({"shield.threshold": threshold, "shield.margin": margin})
    pattern = r"shift.*shield\.threshold: .* at or below human\.fatigue_start = 0\.2"
    with pytest.raises(ScenarioError, match=pattern):
        check_scenario(scenario, EpisodeOptions(method="paper+shield"))
    with pytest.raises(ScenarioError, match=pattern):
        check_campaign(scenario, ["paper", "threshold+shield"], {})
    with pytest.raises(ScenarioError, match=pattern):
        Episode(scenario, EpisodeOptions(method="fastest+shield", cycles=10))
    with pytest.raises(ScenarioError, match=pattern):
        check_scenario(scenario.with_overrides({"shield.enabled": True}), EpisodeOptions(method="paper"))
    check_scenario(scenario, EpisodeOptions(method="paper"))  # no shield, no limit
    check_campaign(scenario, ["paper", "threshold"], {})
    check_scenario(SHIFT.with_overrides({"shield.threshold": 0.2101}), EpisodeOptions(method="paper+shield"))


def test_a_third_party_fmus_start_above_the_limit_is_refused_when_the_episode_opens():
    scenario = load_scenario("shift").with_overrides({"shield.threshold": 0.3})
    with pytest.raises(ScenarioError, match=r"shield\.threshold: .* at or below the fatigue the humans' FMUs start"):
        run(
            "paper+shield",
            scenario,
            cycles=10,
            fatigue_fmu=str(fmu_path("linear")),
            fmu_map="load=TL,fatigue=fatigue",
            fmu_params={"fatigue_start": 0.35},
        )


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


@pytest.mark.slow
def test_the_issues_run_holds_the_limit():
    """The run in which the former plan (off the step grid, a fixed second of rest after it) let human0 reach
    0.2600189 above the limit 0.26 at cycles 33489-33490: the shift, threshold+shield at threshold 0.27, the
    look-ahead, seed 2, 36000 cycles (about 4 minutes on 2 busy cores). Now no cycle passes the limit."""
    scenario = SHIFT.with_overrides({"shield.mode": "lookahead"})
    ep, log, _ = run("threshold+shield", scenario, cycles=36000, seed=2)
    assert ep.shield is not None and ep.shield.limit == pytest.approx(0.26)
    assert peak_fatigue(log) <= ep.shield.limit
    assert peak_fatigue(log) > ep.shield.limit - 0.001  # (the shield binds: the humans work up to the limit)
