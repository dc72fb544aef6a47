"""The episode's columnar logs, kept in memory and handed to the results writer at the end.

Tables (their columns, types and meanings: :mod:`.tables`, the one source the README's table comes from):
- ``cycles``: one row per communication step (state after the step);
- ``rounds``: one row per auction round with the instance itself (so any round can be re-solved offline), the
  chosen allocation's welfare, every greedy's welfare, the oracle's optimum, LP bound and status;
- ``decisions``: one row per winning bid with the terms that made its value;
- ``tasks``: one row per finished task;
- ``proposals``: with the shield, one row per human bundle the method would choose without it;
- ``timings``: wall-clock cost per cycle and part (not reproducible by nature, so kept apart).
"""

from __future__ import annotations

import math
import time

import numpy as np

from fatigue_auction.twin.cycle_class import CYCLE_CLASSES
from fatigue_auction.twin.tables import (
    CYCLES,
    DECISIONS,
    PROPOSALS,
    ROUND_TIMINGS,
    ROUNDS,
    TASKS,
    TIMING_PARTS,
    numpy_dtype,
)

HUMAN_STATES = ("idle", "walking", "working")

# The per-cycle columns and their in-memory types, in the order cycle() records them (the first, "cycle", is
# the row's index; the per-region fatigue columns are kept apart).
CYCLE_COLUMNS: dict[str, type | np.dtype] = {name: numpy_dtype(CYCLES.column(name).type) for name in CYCLES.names[1:]}
_CLASS_CODE = {name: code for code, name in enumerate(CYCLE_CLASSES)}
_VALUE_COLUMNS = tuple((name, f"value_{name}") for name in ("paper", "los", "local_search"))  # every greedy's welfare


class CycleTimer:
    """Accumulates wall-clock laps of one cycle into the timings columns."""

    def __init__(self, log: EpisodeLog, cycle: int) -> None:
        self._laps, self._cycle, self._t = log._laps, cycle, time.perf_counter()

    def lap(self, part: str) -> None:
        now = time.perf_counter()
        self._laps[part][self._cycle] += (now - self._t) * 1e6  # a list, not an array: cheaper per lap
        self._t = now


class EpisodeLog:
    def __init__(self, cycles: int) -> None:
        self._n = n = cycles
        self._rows: list[tuple] = []  # one tuple per cycle logged alone, in CYCLE_COLUMNS order
        self._row_cycles: list[int] = []  # the cycle of each of them
        self._spans: list[tuple] = []  # still spans logged at once: (first, count, row, t, fatigue, colour)
        self._logged = 0  # cycles logged so far
        self._laps = {part: [0.0] * n for part in TIMING_PARTS}
        self.rounds: dict[str, list] = {k: [] for k in ROUNDS.names}
        self.round_timings: dict[str, list] = {k: [] for k in ROUND_TIMINGS.names}
        self.decision_rows: dict[str, list] = {k: [] for k in DECISIONS.names}
        self.task_rows: dict[str, list] = {k: [] for k in TASKS.names}
        self.proposal_rows: dict[str, list] = {k: [] for k in PROPOSALS.names}
        self.fatigue_columns: dict[str, np.ndarray] = {}  # fatigue_<region> and human<k>_fatigue, by name
        self._task_text: dict[tuple[int, ...], str] = {}  # a bundle's task ids as the decisions table writes them

    @property
    def timings(self) -> dict[str, np.ndarray]:
        """Wall-clock microseconds per cycle, by part of the loop."""
        return {part: np.asarray(laps) for part, laps in self._laps.items()}

    @property
    def n_rounds(self) -> int:
        return len(self.rounds["cycle"])

    def timer(self, cycle: int) -> CycleTimer:
        return CycleTimer(self, cycle)

    def add_wall(self, cycle: int, **seconds: float) -> None:
        """Wall-clock seconds spent per part on a span of cycles, booked on its first ``cycle``."""
        for part, s in seconds.items():
            self._laps[part][cycle] += s * 1e6

    def cycle(
        self,
        i: int,
        t: float,
        fatigue: float,
        colour: int,
        obs,
        workflow,
        auction: bool,
        n_bids: int,
        regions: dict[str, float] | None = None,
        humans: list[float] | None = None,
    ) -> None:
        """Log the state after cycle ``i``. With several agents: ``robot_active`` is any robot,
        ``human_state`` and ``human_station`` are human 0's, ``speed_scale`` robot 0's, and the counts say how
        many; ``regions`` is the fatigue per region (the largest over humans), ``humans`` each human's (given
        when there are several)."""
        self._check_order(i)
        self._rows.append(self._row(t, fatigue, colour, obs, workflow, auction, n_bids))
        self._row_cycles.append(i)
        self._logged += 1
        for name, value in self._fatigue_columns(regions, humans):
            self._float_column(name)[i] = value

    def still_cycles(
        self,
        first: int,
        t: np.ndarray,
        fatigue: np.ndarray,
        colour: np.ndarray,
        obs,
        workflow,
        regions: dict[str, np.ndarray],
        humans: list[np.ndarray] | None = None,
    ) -> None:
        """Log the cycles of a still span at once, from ``first`` on, one per value of ``t``: in each, all but
        the time and the fatigue columns are as after the span (``obs``, ``workflow``), with no auction."""
        self._check_order(first)
        n = len(t)
        self._spans.append((first, n, self._row(math.nan, math.nan, 0, obs, workflow, False, 0), t, fatigue, colour))
        self._logged += n
        for name, values in self._fatigue_columns(regions, humans):
            self._float_column(name)[first : first + n] = values

    @staticmethod
    def _fatigue_columns(regions, humans):
        yield from ((f"fatigue_{region}", value) for region, value in (regions or {}).items())
        yield from ((f"human{k}_fatigue", value) for k, value in enumerate(humans or ()))

    def _check_order(self, i: int) -> None:
        if i != self._logged:
            raise ValueError(f"cycle {i} logged out of order (expected cycle {self._logged})")

    def _float_column(self, name: str) -> np.ndarray:
        column = self.fatigue_columns.get(name)
        if column is None:  # (not setdefault: that would build a whole column every cycle)
            column = self.fatigue_columns[name] = np.full(self._n, math.nan)
        return column

    def _row(self, t: float, fatigue: float, colour: int, obs, workflow, auction: bool, n_bids: int) -> tuple:
        robots, humans = obs.robots, obs.humans
        h0 = humans[0]
        return (
            t,
            fatigue,
            colour,
            any(r.active for r in robots),
            sum(r.active for r in robots),
            sum(h.working for h in humans),
            1 if h0.walking else (2 if h0.working else 0),
            robots[0].speed_scale,
            obs.min_distance,
            obs.protective_distance,
            _CLASS_CODE[obs.cycle_class],
            obs.closest_region or "",
            h0.station or "",
            obs.robot_energy_j,
            len(workflow.pending()),
            len(self.task_rows["task"]),
            workflow.products_done,
            auction,
            n_bids,
            obs.ssm_distance,
            obs.pfl_distance,
            obs.pfl_speed,
            obs.pfl_v_max,
        )

    @property
    def columns(self) -> dict[str, np.ndarray]:
        """The per-cycle table: one array per column, a row per cycle of the episode (zero before logging)."""
        n, rows = self._n, self._rows
        at = np.asarray(self._row_cycles, dtype=np.int64)
        out: dict[str, np.ndarray] = {"cycle": np.arange(n, dtype=np.int32)}
        for k, (name, dtype) in enumerate(CYCLE_COLUMNS.items()):
            column = np.zeros(n, dtype) if dtype is not object else np.empty(n, object)
            if rows:
                column[at] = [row[k] for row in rows]
            for first, count, template, *varying in self._spans:  # t, fatigue and colour vary in a span
                column[first : first + count] = varying[k] if k < len(varying) else template[k]
            out[name] = column
        return out

    def round(self, cycle, inst, task_ids, method, chosen, alloc_s, others, result, lp, partners=None) -> None:
        """One auction round; the instance's task positions are ``task_ids`` (workflow task ids), ``partners``
        per bid the robot of a joint bid (-1 or None: none)."""
        r = self.rounds
        r["cycle"].append(cycle)
        r["bid_partner"].append(np.asarray(partners if partners else [-1] * inst.n_bids, dtype=np.int64))
        r["task_ids"].append(list(task_ids))
        r["n_tasks"].append(inst.n_tasks)
        r["n_bids"].append(inst.n_bids)
        r["allocator"].append(method)
        r["welfare"].append(float(chosen.welfare))
        for name, column in _VALUE_COLUMNS:
            r[column].append(float(others[name]))
        if result is not None:
            opt = float(result.objective)
            r["optimum"].append(opt)
            r["ratio"].append(float(chosen.welfare) / opt if opt > 0 else math.nan)
            r["dual_bound"].append(float(result.dual_bound))
            r["status"].append(result.status)
            r["certificate"].append(result.certificate)
            self.round_timings["oracle_us"].append(result.ms * 1e3)
        else:
            for k in ("optimum", "ratio", "dual_bound"):
                r[k].append(math.nan)
            r["status"].append("unchecked")
            r["certificate"].append("")
            self.round_timings["oracle_us"].append(math.nan)
        r["lp_bound"].append(float(lp))
        # The instance's own arrays (never written after it is built): the results table takes them whole.
        for column, array in (
            ("bid_agent", inst.bid_agent),
            ("bid_ptr", inst.bid_ptr),
            ("bid_tasks", inst.bid_tasks),
            ("bid_values", inst.values),
            ("bid_durations", inst.durations),
            ("capacities", inst.capacities),
        ):
            r[column].append(array)
        self.round_timings["cycle"].append(cycle)
        self.round_timings["allocator_us"].append(alloc_s * 1e6)

    def proposal(
        self, cycle: int, agent: str, tasks: tuple[int, ...], peak: float, admissible: bool, intervened: bool
    ) -> None:
        """A human bundle the method would choose without the shield, and what the shield made of it."""
        p = self.proposal_rows
        for column, value in (
            ("cycle", cycle),
            ("agent", agent),
            ("tasks", self._tasks_text(tasks)),
            ("peak", peak),
            ("admissible", admissible),
            ("intervened", intervened),
        ):
            p[column].append(value)

    def _tasks_text(self, tasks: tuple[int, ...]) -> str:
        text = self._task_text.get(tasks)
        if text is None:  # a bundle wins again and again while it waits: its text is made once
            text = self._task_text[tasks] = ",".join(map(str, tasks))
        return text

    def decisions(self, cycle, rnd, chosen, agent_ids, terms) -> None:
        d = self.decision_rows
        singles = None
        term_columns = [d["term_" + name] for name in terms]
        for j in sorted(chosen.winners.tolist()):
            bid, tasks = rnd.bids[j], rnd.bid_tasks[j]
            d["cycle"].append(cycle)
            partner = rnd.bid_partner[j] if rnd.bid_partner else -1
            d["agent"].append(
                agent_ids[rnd.bid_agent[j]] if partner < 0 else f"{agent_ids[rnd.bid_agent[j]]}+{agent_ids[partner]}"
            )
            d["tasks"].append(self._tasks_text(tasks))
            d["bid"].append(bid.bid)
            for column, value in zip(term_columns, bid.terms, strict=True):
                column.append(value)
            if len(rnd.bid_tasks[j]) > 1 and singles is None:
                singles = _singletons(rnd)
            d["synergy"].append(_synergy(rnd, j, singles))

    def task_done(self, task, agent_id: str, kind: str) -> None:
        t = self.task_rows
        for key, value in (
            ("task", task.id),
            ("product", task.product),
            ("type", task.type),
            ("complexity", task.complexity),
            ("agent", kind),
            ("agent_id", agent_id),
            ("ready_t", task.ready_t),
            ("start_t", task.start_t),
            ("done_t", task.done_t),
        ):
            t[key].append(value)


def _singletons(rnd) -> dict[tuple[int, int], float]:
    """(agent, task) -> that agent's first bid on the task alone."""
    out: dict[tuple[int, int], float] = {}
    for a, ts, b in zip(rnd.bid_agent, rnd.bid_tasks, rnd.bids, strict=True):
        if len(ts) == 1:
            out.setdefault((a, ts[0]), b.bid)
    return out


def _synergy(rnd, j: int, singles: dict[tuple[int, int], float] | None) -> float:
    """Bundle bid minus the sum of the same agent's singleton bids on its tasks (0 for a singleton; NaN when a
    singleton was not offered, e.g. not positive)."""
    tasks = rnd.bid_tasks[j]
    if len(tasks) == 1:
        return 0.0
    assert singles is not None  # the caller makes them before the first bundle
    agent, total = rnd.bid_agent[j], 0.0
    for task in tasks:
        single = singles.get((agent, task))
        if single is None:
            return math.nan
        total += single
    return rnd.bids[j].bid - total
