"""Policies for :class:`~fatigue_auction.gym.env.CellEnv` that read only the observation: the study's greedy
(``paper_policy``, which makes the same choices as the ``paper`` method) and a random one; and the loop that
runs a policy through an episode."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fatigue_auction.gym.env import CellEnv, Obs

Policy = Callable[[Obs], int]


def paper_policy(obs: Obs) -> int:
    """Algorithm 1 of the study, one bid per step: the allowed bid of the highest value per task (b/|S|), the
    lowest index among ties; done when none is allowed. Allowed bids only shrink as bids are chosen, so this
    takes the bids the ``paper`` greedy takes (sort once by b/|S|, take each that still fits)."""
    mask = obs["action_mask"][:-1].astype(bool)
    if not mask.any():
        return len(mask)
    sizes = obs["bid_tasks"].sum(axis=1)
    scores = np.where(mask, obs["bid_value"] / np.maximum(sizes, 1), -np.inf)
    return int(np.argmax(scores))  # (the first of equal scores)


def random_policy(rng: np.random.Generator) -> Policy:
    """A policy that picks uniformly among the allowed actions (done among them)."""

    def act(obs: Obs) -> int:
        return int(rng.choice(np.flatnonzero(obs["action_mask"])))

    return act


def run_policy(env: CellEnv, policy: Policy, seed: int) -> dict[str, Any]:
    """One episode of ``env`` (``reset(seed=seed)``) decided by ``policy``: the summed reward, the summed
    welfare and optimum of the rounds the oracle checked, and the number of rounds and steps."""
    obs, _ = env.reset(seed=seed)
    total = welfare = optimum = 0.0
    rounds = steps = 0
    terminated = False
    while not terminated:
        obs, reward, terminated, _, info = env.step(policy(obs))
        total += reward
        steps += 1
        if "welfare" in info:
            rounds += 1
            welfare += info["welfare"]
            if info["optimum"] == info["optimum"]:  # (NaN: an unchecked round)
                optimum += info["optimum"]
    return {"reward": total, "welfare": welfare, "optimum": optimum, "rounds": rounds, "steps": steps}
