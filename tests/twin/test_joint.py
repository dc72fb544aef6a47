"""The collaborative mode in the co-simulation: a human and a robot on one task, from a rule's pair or a joint
(coalition) bid, with the human's lighter loads and shorter work, both agents held for the whole task."""

from __future__ import annotations

from collections import Counter
from itertools import pairwise

import numpy as np
import pytest

from fatigue_auction.allocators.instance import WDPInstance
from fatigue_auction.oracle import CvxpyOracle, HighsOracle
from fatigue_auction.twin.human import HumanFatigue
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import ScenarioError, load_scenario
from fatigue_auction.twin.workflow import WorkflowConfig
from fatigue_auction.validation.campaign.episode import episode_output

KEY = bytes(range(32))
SHIFT = load_scenario("shift")
FACTORS = WorkflowConfig.from_scenario(SHIFT)
# Joint work made cheap enough that the auction's joint bids win now and then within minutes.
CHEAP_JOINT = SHIFT.with_overrides({"workflow.joint_load_factor": 0.1, "workflow.joint_time_factor": 0.3})


def run(method: str, scenario=SHIFT, cycles: int = 9000, seed: int = 1, **options):
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=cycles, **options))
    log = ep.run()
    return ep, log, episode_output(log, ep.h, scenario, KEY)


def intervals(log) -> dict[str, list[tuple[float, float]]]:
    """Per agent, the (start, done) of the tasks it took part in."""
    out: dict[str, list] = {}
    for ids, start, done in zip(
        log.task_rows["agent_id"], log.task_rows["start_t"], log.task_rows["done_t"], strict=True
    ):
        for agent in ids.split("+"):
            out.setdefault(agent, []).append((start, done))
    return out


@pytest.fixture(scope="module")
def fastest():
    loads: list[tuple[int, dict]] = []  # every load a human's FMUs were given, with the human
    original = HumanFatigue.set_loads

    def spy(self, task_loads):
        loads.append((id(self), dict(task_loads)))
        original(self, task_loads)

    mp = pytest.MonkeyPatch()
    mp.setattr(HumanFatigue, "set_loads", spy)
    try:
        return (*run("fastest"), loads)
    finally:
        mp.undo()


def test_the_fastest_rule_gives_tasks_to_pairs_and_they_finish(fastest):
    _, log, out, _ = fastest
    kinds = Counter(log.task_rows["agent"])
    assert kinds["joint"] >= 10 and kinds["human"] > 0 and kinds["robot"] > 0
    joint = [a for a, k in zip(log.task_rows["agent_id"], log.task_rows["agent"], strict=True) if k == "joint"]
    assert all(a.count("+") == 1 and a.startswith("human") and "+robot" in a for a in joint)
    # An agent of a joint task does nothing else meanwhile: nobody's tasks overlap.
    for agent, spans in intervals(log).items():
        spans.sort()
        assert all(b[0] >= a[1] for a, b in pairwise(spans)), agent
    assert out.summary["joint_tasks"] == kinds["joint"]
    assert out.summary["tasks_done"] == sum(kinds.values())
    # Both agents of a joint task are busy with it (the humans under their pseudonyms).
    busy = {k[len("busy_pct_") :] for k in out.summary if k.startswith("busy_pct_")}
    assert {"robot0", "robot1"} <= busy and sum(b.startswith("op-") for b in busy) == 3 and len(busy) == 5
    decisions = out.tables["tasks"].column("agent_id").to_pylist()
    assert all(a.startswith("op-") and a.count("+robot") == 1 for a in decisions if "+" in a)


def test_a_joint_task_loads_its_human_at_the_joint_factor(fastest):
    _, _, _, loads = fastest
    # The loads a station's task puts on a human alone (complexity 0, 1, 2), and at the joint factor.
    alone = {tuple(sorted((r, v[c]) for r, v in t.loads.items())) for t in FACTORS.tasks.values() for c in range(3)}
    joint = {
        tuple(sorted((r, v[c] * FACTORS.joint_load_factor) for r, v in t.loads.items()))
        for t in FACTORS.tasks.values()
        for c in range(3)
    }
    given = {tuple(sorted(load.items())) for _, load in loads if load}
    assert given & joint and given & alone and given <= alone | joint


def test_the_event_engine_runs_the_joint_episode_of_the_step_loop():
    from fatigue_auction.validation.campaign.results import is_wall_clock

    tables = {}
    for engine in ("step", "event"):
        _, log, out = run("fastest", cycles=3000, cadence="event", engine=engine)
        tables[engine] = {n: t for n, t in out.tables.items() if not is_wall_clock(f"{n}/part-0.parquet")}
        assert "joint" in log.task_rows["agent"]
    assert [n for n in tables["step"] if not tables["step"][n].equals(tables["event"][n])] == []


@pytest.mark.slow
def test_the_auction_wins_and_runs_joint_bids_and_the_oracle_solves_their_rounds_alike():
    _, log, _ = run("paper", CHEAP_JOINT, cycles=12000)
    assert "joint" in log.task_rows["agent"]
    assert any("+" in a for a in log.decision_rows["agent"])
    r = log.rounds
    rounds = [k for k, p in enumerate(r["bid_partner"]) if (np.asarray(p) >= 0).any()]
    assert len(rounds) > 20
    # (a round whose MIP hit oracle.time_limit_s, as on a loaded machine, logged its incumbent, not the optimum)
    rounds = [k for k in rounds if r["status"][k] == "optimal"]
    highs, cvx = HighsOracle(), CvxpyOracle()
    for k in rounds[:: max(1, len(rounds) // 8)]:
        partner = list(r["bid_partner"][k])
        inst = WDPInstance(
            n_tasks=r["n_tasks"][k],
            n_agents=len(r["capacities"][k]),
            bid_agent=r["bid_agent"][k],
            bid_ptr=r["bid_ptr"][k],
            bid_tasks=r["bid_tasks"][k],
            values=r["bid_values"][k],
            durations=r["bid_durations"][k],
            capacities=r["capacities"][k],
            xor_group=np.full(r["n_bids"][k], -1),
            bid_agent_ptr=np.concatenate([[0], np.cumsum([1 + (q >= 0) for q in partner])]),
            bid_agents=[
                a for a, q in zip(r["bid_agent"][k], partner, strict=True) for a in ((a, q) if q >= 0 else (a,))
            ],
        )
        assert inst.has_coalitions
        a, b = highs.solve(inst), cvx.solve(inst)
        assert a.objective == pytest.approx(b.objective, rel=1e-6, abs=1e-9) == pytest.approx(r["optimum"][k])
        # a joint winner holds both its agents' capacity
        assert inst.is_feasible(np.asarray(a.winners))


def test_the_shield_covers_joint_work():
    """fastest with the shield keeps every human at or below the limit itself, where fastest without it takes a
    human past the threshold in the same window; joint picks are looked ahead and some refused."""
    scenario = SHIFT.with_overrides({"shield.threshold": 0.27})
    ep, log, _ = run("fastest+shield", scenario, cycles=3000)
    _, free, _ = run("fastest", scenario, cycles=3000)

    def peak(log) -> float:
        return max(float(np.nanmax(v)) for k, v in log.fatigue_columns.items() if k.endswith("_fatigue"))

    assert peak(free) > 0.27 + 0.01
    assert peak(log) <= ep.shield.limit
    p = log.proposal_rows
    agents = p["agent"]
    assert any("+" in a for a in agents) and any("+" not in a for a in agents)
    refused_joint = [
        (c, a, t)
        for c, a, t, ok in zip(p["cycle"], agents, p["tasks"], p["admissible"], strict=True)
        if "+" in a and not ok
    ]
    assert refused_joint  # a joint pick refused ...
    started = {
        (round(s / ep.h), a, str(t))
        for s, t, a in zip(log.task_rows["start_t"], log.task_rows["task"], log.task_rows["agent_id"], strict=True)
    }
    assert started.isdisjoint(refused_joint)  # ... is not started by that pair in that round
    assert "joint" in log.task_rows["agent"]


def test_joint_keys_are_checked():
    for over, message in (
        (
            {"workflow.tasks.station_1.baseline": "joint", "workflow.tasks.station_1.joint": False},
            "baseline.*joint = true",
        ),
        ({"workflow.joint_load_factor": 0.0}, "joint_load_factor"),
        ({"workflow.joint_time_factor": 1.5}, "joint_time_factor"),
    ):
        with pytest.raises(ScenarioError, match=message):
            WorkflowConfig.from_scenario(SHIFT.with_overrides(over))
    lone = load_scenario().with_overrides({"workflow.tasks.material_delivery.joint": True})
    with pytest.raises(ScenarioError, match=r"joint.*both a human_station and a robot_station"):
        WorkflowConfig.from_scenario(lone)
