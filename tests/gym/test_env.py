"""The Gymnasium environment (``fatigue_auction.gym``): gymnasium's checker, exact reproduction from a seed,
the masks, and the study's greedy as a policy writing the very files of the campaign's ``paper`` episode."""

from __future__ import annotations

import hashlib
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fatigue_auction.gym import ENV_ID, CellEnv, paper_policy, random_policy, run_policy
from fatigue_auction.validation.campaign.engine import episode_seed
from fatigue_auction.validation.campaign.keys import campaign_key
from fatigue_auction.validation.campaign.results import EpisodeSpec, Manifest, ResultsWriter
from fatigue_auction.validation.campaign.start import start_campaign

CYCLES = 300  # 30 s of the study: 58 rounds of its first products (seed 1)
SEED = 1


def test_gymnasiums_checker_passes():
    env = gymnasium.make(ENV_ID, cycles=60, disable_env_checker=True).unwrapped
    check_env(env, skip_render_check=True)
    env.close()


def test_a_seed_reproduces_the_episode_exactly():
    env = CellEnv(cycles=120)

    def trace(seed: int) -> list:
        policy = random_policy(np.random.default_rng(7))
        obs, _ = env.reset(seed=seed)
        out, terminated = [], False
        while not terminated:
            action = policy(obs)
            obs, reward, terminated, _, info = env.step(action)
            out.append((action, reward, obs["time_s"][0], info.get("optimum")))
        return out

    first = trace(11)
    assert first == trace(11) and len(first) > 20
    assert first != trace(12)  # another seed, other arrivals and draws


def test_the_mask_keeps_every_choice_feasible_and_info_has_the_optimum():
    env = CellEnv(cycles=200)
    obs, info = env.reset(seed=3)
    policy = random_policy(np.random.default_rng(0))
    terminated, closed = False, 0
    while not terminated:
        mask = obs["action_mask"]
        assert mask[-1] == 1 and (info["action_mask"] == mask.astype(bool)).all()
        assert not (mask[:-1] & ~obs["bid_mask"].astype(bool)).any()  # no empty bid slot is allowed
        obs, _, terminated, _, info = env.step(policy(obs))
        if "welfare" in info:
            closed += 1
            assert info["welfare"] <= info["optimum"] + 1e-9 and info["regret"] >= -1e-9
            assert set(info["greedy_welfare"]) == {"paper", "los", "local_search"}
    assert closed == env.episode.log.n_rounds >= 3
    # A masked-out action is a no-op, not a crash: the checker and random agents send them.
    obs, _ = env.reset(seed=3)
    blocked = int(np.flatnonzero(obs["action_mask"] == 0)[0])
    after, reward, _, _, info = env.step(blocked)
    assert info["invalid_action"] and reward == 0.0 and (after["chosen"] == obs["chosen"]).all()


def files(root: Path) -> dict[str, str]:
    """The reproducible episode files of a results directory, by path, hashed (timings left out)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.glob("*/method=*/episode=*/*.parquet"))
        if "timings" not in str(p)
    }


@pytest.mark.parametrize("method", ["paper", "paper+shield"])
def test_the_paper_greedy_as_a_policy_is_the_campaigns_paper(tmp_path, method):
    """Two paths to one episode: the campaign's method ``paper`` (its allocator), and the environment decided
    bid by bid by ``paper_policy`` from the observations alone; the same seed gives the same rounds, welfare and
    (without the shield, whose proposals only the method logs) byte-identical files."""
    campaign = tmp_path / "campaign"
    start_campaign(
        load_study(), [method], 1, SEED, campaign, {"cycles": CYCLES}, workers=1, progress=False, command=["test"]
    )
    env = CellEnv(method=method, cycles=CYCLES, label=method)
    result = run_policy(env, paper_policy, episode_seed(SEED, 0))
    import pandas as pd

    rounds = pd.read_parquet(campaign / "rounds")
    assert result["rounds"] == len(rounds) > 30
    assert env.episode.log.rounds["welfare"] == rounds["welfare"].tolist()  # round by round, exactly
    assert result["welfare"] == pytest.approx(rounds["welfare"].sum(), rel=1e-12)
    assert result["reward"] == pytest.approx(result["welfare"], rel=1e-12)  # welfare reward: the rounds' sum
    mine = tmp_path / "env"
    spec = EpisodeSpec(method, 0, episode_seed(SEED, 0))
    with ResultsWriter(mine) as writer:
        writer.write_manifest(Manifest(), [spec])
        # The campaign's pseudonym key (kept in the test session's cache), so that the humans' names agree.
        key = campaign_key({"scenario": load_study().data, "options": {"cycles": CYCLES}, "seed": SEED}, None)
        writer.write_episode(spec, env.episode_output(key))
    got, want = files(mine), files(campaign)
    assert got.keys() == want.keys()
    same = {k for k in got if got[k] == want[k]}
    assert same == (set(got) if method == "paper" else {k for k in got if not k.startswith("proposals")})


def load_study():
    from fatigue_auction.twin.scenario import load_scenario

    return load_scenario()


def test_the_shift_reward_is_tasks_done_minus_the_price_of_time_above_red():
    env = CellEnv(cycles=300, reward="shift", fatigue_price=5.0)
    result = run_policy(env, paper_policy, 4)
    done = len(env.episode.log.task_rows["task"])
    assert done > 0 and result["reward"] == pytest.approx(done - 5.0 * env.hours_above_red())
    output = env.episode_output(b"k" * 32)
    fatigue = output.tables["cycles"]["fatigue"].to_numpy()  # (one human: the cycles' own fatigue)
    assert env.hours_above_red() == pytest.approx(np.count_nonzero(fatigue > env.red_min) * 0.1 / 3600)


def test_the_shift_cell_runs_with_joint_bids_in_its_rounds():
    env = CellEnv("shift", cycles=400)
    result = run_policy(env, paper_policy, 5)
    assert result["rounds"] > 0 and result["welfare"] <= result["optimum"] + 1e-9
    assert env.n_agents == 5


def test_bad_options_are_refused_naming_them():
    with pytest.raises(ValueError, match="reward must be one of welfare, shift"):
        CellEnv(reward="tasks")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        CellEnv(method="nope")
    env = CellEnv(cycles=CYCLES, max_bids=1)  # (the study's rounds have up to 6 bids)
    with pytest.raises(ValueError, match=r"round 1 has 2 tasks and 5 bids: more than max_tasks = 16 or max_bids = 1"):
        run_policy(env, paper_policy, episode_seed(SEED, 0))
