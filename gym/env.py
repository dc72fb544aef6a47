"""The cell as a Gymnasium environment: a learner allocates the auction rounds of a real episode.

An episode is the co-simulation's own (:meth:`~fatigue_auction.twin.master.Episode.rounds`: the FMUs, the
PyBullet cell, arrivals, breaks and the shield as the scenario and ``method`` configure them); every round
that has bids waits for the learner. A round is decided bid by bid: each step picks one bid (the action mask
allows only the bids that still fit: tasks free, capacities, XOR groups, with the shield only admissible ones)
or ``done`` (action ``max_bids``); the round closes on ``done`` or when no bid fits any more, and the episode
then runs to its next round. The chosen bids are checked by the oracle as any method's (``info``).

Rewards (``reward``): ``"welfare"`` gives each picked bid's value (a round's rewards sum to its welfare);
``"shift"`` gives the tasks finished since the last step, and at the episode's end minus ``fatigue_price``
per human-hour above the semaphore's red threshold (the shift objective: tasks done minus a price on time
above the fatigue limit).
"""

from __future__ import annotations

from collections.abc import Generator
from pathlib import Path
from typing import Any, Literal

import gymnasium
import numpy as np
from gymnasium import spaces

from fatigue_auction.allocators import Allocation
from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.allocation import OpenRound
from fatigue_auction.twin.episode_config import EpisodeOptions
from fatigue_auction.twin.master import Episode
from fatigue_auction.twin.scenario import Scenario, load_scenario
from fatigue_auction.validation.campaign.results import EpisodeOutput

Obs = dict[str, np.ndarray]
REWARDS = ("welfare", "shift")


def _flags(*shape: int) -> spaces.Box:
    return spaces.Box(0, 1, shape, dtype=np.int8)


def _reals(*shape: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape, dtype=np.float64)


class CellEnv(gymnasium.Env[dict[str, Any], Any]):
    """The auction rounds of the cell's episodes, one bid per step (see the module docstring).

    ``scenario``: a scenario file or :class:`Scenario` (default: the study's); ``method``: the built-in method
    whose cross-checks run beside the learner, with ``+shield`` for the shield (the learner then sees only the
    admissible bids); ``cycles``, ``oracle``, ``oracle_every``, ``cadence``, ``engine``: as for
    ``fatigue-auction run``. ``max_tasks``, ``max_bids``: the observation's fixed sizes (a round with more is an
    error naming the option). ``label``: the method's name in the episode's tables.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's own class attribute)

    def __init__(
        self,
        scenario: str | Path | Scenario | None = None,
        *,
        method: str = "paper",
        cycles: int | None = None,
        max_tasks: int = 16,
        max_bids: int = 128,
        reward: Literal["welfare", "shift"] = "welfare",
        fatigue_price: float = 10.0,
        oracle: Literal["highs", "cvxpy", "off"] = "highs",
        oracle_every: int | None = None,
        cadence: Literal["cycle", "event"] | None = None,
        engine: Literal["step", "event"] | None = None,
        label: str = "policy",
    ) -> None:
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        if max_tasks < 1 or max_bids < 1:
            raise ValueError(f"max_tasks and max_bids must be >= 1, got {max_tasks} and {max_bids}")
        if not fatigue_price >= 0:
            raise ValueError(f"fatigue_price must be >= 0, got {fatigue_price!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.options: dict[str, Any] = dict(method=method, cycles=cycles, oracle=oracle, oracle_every=oracle_every)
        self.options.update(cadence=cadence, engine=engine)
        EpisodeOptions(**self.options)  # checked now (a bad method names itself), not at the first reset
        self.max_tasks, self.max_bids, self.reward_kind, self.fatigue_price = max_tasks, max_bids, reward, fatigue_price
        self.label = label
        agents = self.scenario.data["agents"]
        self.n_agents = n = int(agents["humans"]) + int(agents["robots"])
        self.red_min = float(self.scenario.data["semaphore"]["red_min"])
        T, B = max_tasks, max_bids
        self._spaces = spaces.Dict(
            {
                "task_mask": _flags(T),  # a task of the round in this slot
                "task_free": _flags(T),  # not yet in a chosen bid
                "task_waited_s": spaces.Box(0.0, np.inf, (T,), np.float64),
                "task_stage": spaces.Box(0, np.iinfo(np.int64).max, (T,), np.int64),
                "bid_mask": _flags(B),
                "bid_value": _reals(B),
                "bid_duration": spaces.Box(0.0, np.inf, (B,), np.float64),
                "bid_agent": spaces.Box(0, n - 1, (B,), np.int64),  # the lead agent (a joint bid's human)
                "bid_partner": spaces.Box(-1, n - 1, (B,), np.int64),  # a joint bid's robot, else -1
                "bid_tasks": _flags(B, T),
                "chosen": _flags(B),
                "capacity_left": spaces.Box(-np.inf, np.inf, (n,), np.float64),  # seconds (inf: unbounded)
                "agent_kind": _flags(n),  # 0 a human, 1 a robot
                "fatigue": spaces.Box(0.0, 1.0, (n,), np.float64),  # a human's; 0 for a robot
                "colour": spaces.Box(0, 2, (n,), np.int8),  # a human's semaphore: 0 green, 1 orange, 2 red
                "busy": _flags(n),  # running a task
                "on_break": _flags(n),
                "queued": spaces.Box(0, np.iinfo(np.int64).max, (n,), np.int64),  # tasks in its queue
                "time_s": spaces.Box(0.0, np.inf, (1,), np.float64),
                "action_mask": _flags(B + 1),  # the bids that still fit, and done
            }
        )
        self.observation_space = self._spaces
        self.action_space = spaces.Discrete(B + 1)
        self.done_action = B
        self._episode: Episode | None = None
        self._loop: Generator[OpenRound, Allocation | None, None] | None = None
        self._round: OpenRound | None = None
        self._chosen: list[int] = []
        self._tasks_seen = 0
        self._opened = 0  # rounds opened (or episodes ended): the mask's key with the bids chosen
        self._mask_key: tuple[int, int] | None = None
        self._mask_now = np.zeros(max_bids + 1, np.int8)

    # ------------------------------------------------------------------ the Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        """Start an episode. ``seed`` is the episode's seed (a campaign's episode ``e`` of seed ``s`` has
        :func:`~fatigue_auction.validation.campaign.engine.episode_seed` (s, e)); without one, a seed is drawn
        from the environment's generator (seeded by the first ``reset(seed=...)``)."""
        super().reset(seed=seed)
        self._stop()
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**63))
        self._episode = Episode(self.scenario, EpisodeOptions(seed=episode_seed, **self.options))
        self._loop = self._episode.rounds(ask=True)
        self._tasks_seen = 0
        self._advance(None)
        return self._observation(), self._info()

    def step(self, action: int) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        if self._round is None:
            raise RuntimeError("the episode has ended: call reset()")
        action = int(action)
        mask = self._mask()
        info: dict[str, Any] = {}
        reward = 0.0
        if not (0 <= action <= self.done_action and mask[action]):
            info["invalid_action"] = True  # a no-op: the round waits for an allowed action
        elif action != self.done_action:
            self._chosen.append(action)
            if self.reward_kind == "welfare":
                reward = float(self._round.rnd.instance.values[action])
        if action == self.done_action or not self._mask()[: self.done_action].any():
            info.update(self._close())
            if self.reward_kind == "shift":
                reward += self._shift_reward()
        terminated = self._round is None
        info.update(self._info())
        return self._observation(), reward, terminated, False, info

    def close(self) -> None:
        self._stop()

    def action_masks(self) -> np.ndarray:
        """The allowed actions as booleans (the convention of maskable learners such as sb3-contrib's)."""
        return self._mask().astype(bool)

    # ------------------------------------------------------------------ the episode
    @property
    def episode(self) -> Episode:
        if self._episode is None:
            raise RuntimeError("no episode yet: call reset()")
        return self._episode

    def _advance(self, chosen: Allocation | None) -> None:
        """Run the episode to its next round with bids (sending ``chosen`` for the open one), or to its end."""
        assert self._loop is not None
        try:
            self._opened += 1
            self._round = next(self._loop) if chosen is None else self._loop.send(chosen)
        except StopIteration:
            self._round, self._loop = None, None
        if self._round is not None:
            self.episode.allocation.label = self.label  # (set before the first round is logged)
            inst = self._round.rnd.instance
            if inst.n_tasks > self.max_tasks or inst.n_bids > self.max_bids:
                raise ValueError(
                    f"round {self.episode.log.n_rounds} has {inst.n_tasks} tasks and {inst.n_bids} bids: more than "
                    f"max_tasks = {self.max_tasks} or max_bids = {self.max_bids}; make the environment with larger ones"
                )
        self._chosen = []

    def _close(self) -> dict[str, Any]:
        """Decide the open round with the chosen bids; what the oracle and the greedies made of it."""
        assert self._round is not None
        inst = self._round.rnd.instance
        winners = np.sort(np.asarray(self._chosen, dtype=np.int64))
        self._advance(Allocation(winners, inst.welfare(winners)))
        last = self.episode.allocation.last
        assert last is not None
        optimum = float(last.checked.objective) if last.checked is not None else float("nan")
        return {
            "round": self.episode.log.n_rounds - 1,
            "welfare": last.chosen.welfare,  # the learner's
            "optimum": optimum,  # the oracle's, on the same round (NaN on a round it does not check)
            "regret": optimum - last.chosen.welfare,
            "greedy_welfare": dict(last.welfare),  # paper, los and local search on the same round
        }

    def _shift_reward(self) -> float:
        """Tasks finished since the last call; at the episode's end minus the price of the time above red."""
        log = self.episode.log
        done = len(log.task_rows["task"])
        reward, self._tasks_seen = float(done - self._tasks_seen), done
        if self._round is None:
            reward -= self.fatigue_price * self.hours_above_red()
        return reward

    def hours_above_red(self) -> float:
        """Human-hours the episode so far spent above the semaphore's red threshold (each human's logged fatigue
        after each cycle, the episode's own cycles table)."""
        ep = self.episode
        # Cycles not yet logged hold 0 (NaN per human): never above.
        per_human = [v for k, v in ep.log.fatigue_columns.items() if k.startswith("human")]
        series = per_human or [ep.log.columns["fatigue"]]
        cycles = sum(int(np.count_nonzero(np.asarray(v) > self.red_min)) for v in series)
        return cycles * ep.h / 3600.0

    def episode_output(self, pseudonym_key: bytes | None = None) -> EpisodeOutput:
        """The finished episode's tables and summary as a campaign's episode function returns them, for
        :class:`~fatigue_auction.validation.campaign.results.ResultsWriter` (the same files a campaign writes).
        A scenario that pseudonymises the humans (the study's does) needs ``pseudonym_key``, e.g. a campaign's
        (:func:`~fatigue_auction.validation.campaign.keys.campaign_key`)."""
        if self._episode is None or self._round is not None:
            raise RuntimeError("the episode has not ended")
        from fatigue_auction.validation.campaign.episode import episode_output

        return episode_output(self._episode.log, self._episode.h, self.scenario, pseudonym_key)

    def _stop(self) -> None:
        if self._loop is not None:
            self._loop.close()  # (the episode tears down its FMUs and cell)
        self._loop, self._round = None, None
        self._opened += 1

    # ------------------------------------------------------------------ observations
    def _mask(self) -> np.ndarray:
        """The allowed actions now (kept until a bid is chosen or the round changes: a step asks several times)."""
        key = (self._opened, len(self._chosen))
        if self._mask_key != key:
            self._mask_key, self._mask_now = key, self._allowed()
        return self._mask_now.copy()

    def _allowed(self) -> np.ndarray:
        mask = np.zeros(self.done_action + 1, np.int8)
        mask[self.done_action] = 1
        if self._round is None:
            return mask
        inst = self._round.rnd.instance
        chosen = self._chosen
        taken = set(chosen)
        for j in range(inst.n_bids):
            if j not in taken and inst.is_feasible(np.array([*chosen, j], dtype=np.int64)):
                mask[j] = 1
        return mask

    def _observation(self) -> Obs:
        obs = {k: np.zeros(s.shape or (), s.dtype) for k, s in self._spaces.spaces.items()}
        obs["bid_partner"][:] = -1
        obs["action_mask"] = self._mask()
        ep = self._episode
        if ep is None or self._round is None:
            return obs
        rnd, t = self._round.rnd, self._round.t
        inst = rnd.instance
        tasks = ep.workflow.tasks
        n, m = inst.n_tasks, inst.n_bids
        obs["task_mask"][:n] = 1
        free = np.ones(n, np.int8)
        for j in self._chosen:
            free[inst.bundle(j)] = 0
        obs["task_free"][:n] = free
        obs["task_waited_s"][:n] = [max(0.0, t - tasks[i].ready_t) for i in rnd.task_ids]
        obs["task_stage"][:n] = [tasks[i].stage for i in rnd.task_ids]
        obs["bid_mask"][:m] = 1
        obs["bid_value"][:m] = inst.values
        obs["bid_duration"][:m] = inst.durations
        obs["bid_agent"][:m] = inst.bid_agent
        obs["bid_partner"][:m] = [p if p >= 0 else -1 for p in rnd.bid_partner] if rnd.bid_partner else -1
        for j in range(m):
            obs["bid_tasks"][j, inst.bundle(j)] = 1
        obs["chosen"][self._chosen] = 1
        used = inst.agent_usage(np.asarray(self._chosen, dtype=np.int64))
        obs["capacity_left"][: inst.n_agents] = inst.capacities - used
        floor = ep.floor
        for a in floor.agents:
            k = a.index
            obs["agent_kind"][k] = 0 if a.kind is AgentKind.HUMAN else 1
            obs["busy"][k] = a.current is not None
            obs["queued"][k] = len(a.queue)
            if a.kind is AgentKind.HUMAN:
                f = min(1.0, max(0.0, ep.humans[k].fatigue))
                obs["fatigue"][k] = f
                obs["colour"][k] = ep.semaphore.colour(f)
                obs["on_break"][k] = floor.on_break[a.slot]
        obs["time_s"][0] = t
        return obs

    def _info(self) -> dict[str, Any]:
        return {"action_mask": self._mask().astype(bool), "rounds": self.episode.log.n_rounds}
