"""One human's fatigue: a fatigue FMU instance per body region, combined into the scalar the cell uses.

The scalar fatigue f (semaphore, bids, task slow-down) is the largest region output: the most tired muscle
group limits the human. A third-party FMU is a single "region" that receives the
largest load of the current task.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from fatigue_auction.allocators.round_builder import PlannedTask
from fatigue_auction.fmus.interface import FatigueModel

# A region a task does not load is at rest while the human works elsewhere; for the models here (3CC-r,
# Ma with recovery, linear without) rest never raises fatigue, so its current value bounds it from above.
ALL_REGIONS = "all"


class HumanFatigue:
    def __init__(
        self, regions: Sequence[str], make_unit: Callable[[str], FatigueModel], load_factor: float = 1.0
    ) -> None:
        """``load_factor`` scales every task load this human receives (capped at 1: all of MVC)."""
        if not regions:
            raise ValueError("a human needs at least one fatigue region")
        self.load_factor = load_factor
        self.units: dict[str, FatigueModel] = {}
        try:
            for region in regions:
                self.units[region] = make_unit(region)
        except BaseException:
            self.close()
            raise
        self.single = list(self.units) == [ALL_REGIONS]
        self._loaded_of: dict[int, tuple] = {}  # per task loads mapping (by id): see _loaded

    @property
    def fatigue(self) -> float:
        return max(u.fatigue for u in self.units.values())

    def region_fatigue(self) -> dict[str, float]:
        return {r: u.fatigue for r, u in self.units.items()}

    def project(self, loads: Mapping[str, float]) -> dict[str, float]:
        """A task's loads as this human's units receive them: per region (one "all" region for a third-party
        FMU: the largest), times the load factor, capped at 1."""
        f = self.load_factor
        if self.single:
            return {ALL_REGIONS: min(1.0, f * max(loads.values(), default=0.0))}
        unknown = set(loads) - set(self.units)
        if unknown:
            raise KeyError(f"task loads regions without a fatigue model: {', '.join(sorted(unknown))}")
        return {r: min(1.0, f * float(loads.get(r, 0.0))) for r in self.units}

    def _loaded(self, loads: Mapping[str, float]) -> tuple[list[tuple[str, float]], list[FatigueModel]]:
        """The (region, load) pairs a task's loads put on the regions, and the units they leave at rest. Kept
        per mapping for the look-ahead, which asks for the same pending tasks' loads every cycle; a copy of
        the mapping checks that it has not changed since."""
        entry = self._loaded_of.get(id(loads))
        if entry is None or entry[0] != loads:
            pairs, resting = [], []
            for r, tl in self.project(loads).items():
                if tl > 0:
                    pairs.append((r, tl))
                else:
                    resting.append(self.units[r])
            if len(self._loaded_of) >= 1024:  # the tasks of an episode come and go
                self._loaded_of.clear()
            entry = self._loaded_of[id(loads)] = (dict(loads), pairs, resting)
        return entry[1], entry[2]

    def set_loads(self, loads: Mapping[str, float]) -> None:
        """Target load per region for the next step; regions not named rest."""
        for region, tl in self.project(loads).items():
            self.units[region].set_load(tl, rest=tl <= 0.0)

    def step(self, h: float) -> None:
        for unit in self.units.values():
            unit.step(h)

    def predict(self, tasks: Sequence[PlannedTask]) -> list[float]:
        """Scalar fatigue after each task of a planned sequence, from the FMUs' own look-ahead.

        Only the regions the sequence loads are stepped ahead (one pass each); the others keep their current
        value, an upper bound (see the module note). The FMU states are restored afterwards: looking ahead
        leaves no trace on the trajectory.
        """
        return self.predict_many([tasks])[0]

    def predict_many(self, plans: Sequence[Sequence[PlannedTask]]) -> list[list[float]]:
        """``[self.predict(plan) for plan in plans]`` with fewer FMU passes: where a plan begins another one
        (a bundle's first tasks are often a bundle of their own), a region's values for it are read off the
        longer plan's pass, since stepping ahead from the same state gives the same values either way."""
        if all(len(plan) == 1 for plan in plans):
            return self._predict_single_tasks(plans)
        units = self.units
        projections: dict[int, tuple[dict[str, float], set[str]]] = {}  # per task's loads: projected, loaded
        sequences: dict[str, list[tuple]] = {r: [] for r in units}  # per region: (walk s, load, work s) tasks
        wanted = []  # per plan: the regions it loads and (region, its sequence's number there)
        for plan in plans:
            projected: list[dict[str, float]] = []
            loaded: set[str] = set()
            for _, loads, _ in plan:
                entry = projections.get(id(loads))
                if entry is None:
                    p = self.project(loads)
                    entry = projections[id(loads)] = (p, {r for r, tl in p.items() if tl > 0})
                projected.append(entry[0])
                loaded = entry[1] if len(plan) == 1 else loaded | entry[1]
            regions = []
            for r in units:  # the others keep their current value
                if r in loaded:
                    regions.append((r, len(sequences[r])))
                    if len(plan) == 1:  # most plans: one task
                        ((walk, _, work),) = plan
                        sequences[r].append(((walk, projected[0][r], work),))
                    else:
                        sequences[r].append(
                            tuple((walk, p[r], work) for (walk, _, work), p in zip(plan, projected, strict=True))
                        )
            wanted.append((loaded, regions))
        # Per region, one FMU pass for each sequence that does not begin a longer one (longest first).
        results: dict[str, list[list[float]]] = {}
        run_of: dict[str, Sequence[int]] = {}  # per region, per sequence: the run its values are read from
        for r, seqs in sequences.items():
            if not seqs:
                continue
            if max(map(len, seqs)) == 1:  # single tasks: nothing begins another
                runs, run_of[r] = seqs, range(len(seqs))
            else:
                runs = []
                source: dict[tuple, int] = {}  # sequence -> the run it is read from
                for seq in sorted(set(seqs), key=len, reverse=True):
                    if seq not in source:
                        for k in range(1, len(seq) + 1):
                            source.setdefault(seq[:k], len(runs))
                        runs.append(seq)
                run_of[r] = [source[seq] for seq in seqs]
            results[r] = _predict_tasks(units[r], runs)
        now = {r: u.fatigue for r, u in units.items()}
        out = []
        for plan, (loaded, regions) in zip(plans, wanted, strict=True):
            rest = max((now[r] for r in units if r not in loaded), default=0.0)
            if len(plan) == 1:
                value = rest
                for r, j in regions:
                    after = results[r][run_of[r][j]][0]
                    if after > value:  # as max(rest, ...) picks
                        value = after
                out.append([value])
                continue
            n = len(plan)  # a plan read off a longer one's pass takes that pass's first n values
            afters = [results[r][run_of[r][j]][:n] for r, j in regions]
            out.append([max(rest, *column) for column in zip(*afters, strict=True)] if afters else [rest] * n)
        return out

    def _predict_single_tasks(self, plans: Sequence[Sequence[PlannedTask]]) -> list[list[float]]:
        """:meth:`predict_many` when every plan is one task (most rounds): no plan begins another, so each
        region steps each plan that loads it, and the bookkeeping is one pass over the plans."""
        sequences: dict[str, list[tuple]] = {}  # per loaded region: its one-task plans, in plan order
        wanted = []  # per plan: the units it leaves at rest, its regions with its number in their sequences
        for ((walk, loads, work),) in plans:
            pairs, resting = self._loaded(loads)
            regions = []
            for r, tl in pairs:
                seqs = sequences.get(r)
                if seqs is None:
                    seqs = sequences[r] = []
                regions.append((r, len(seqs)))
                seqs.append(((walk, tl, work),))
            wanted.append((resting, regions))
        units = self.units
        results = {r: _predict_tasks(units[r], seqs) for r, seqs in sequences.items()}
        out = []
        for resting, regions in wanted:
            value = max([u.fatigue for u in resting], default=0.0)  # the others keep their current value
            for r, j in regions:
                after = results[r][j][0]
                if after > value:  # as max(rest, ...) picks
                    value = after
            out.append([value])
        return out

    def predict_peaks(self, plans: Sequence[Sequence[PlannedTask]], h: float, tail_max_s: float = 0.0) -> list[float]:
        """Per plan, the largest scalar fatigue over it (the current value included), read after every step of
        ``h``, and over the rest after it while the fatigue still rises (at most ``tail_max_s``): the fatigue
        shield's look-ahead (:func:`fatigue_auction.fmus.peaks.plan_peaks`). A region the plan does not load
        rests throughout: its peak is that of rest from now (the rise after its last work included), one
        look-ahead per region, not per plan. The FMUs are left as they were."""
        from fatigue_auction.fmus.peaks import plan_peaks

        out = [-math.inf] * len(plans)
        projected = [[(walk, self.project(loads), work) for walk, loads, work in plan] for plan in plans]
        for region, unit in self.units.items():
            wanted, segments = [], []
            for k, plan in enumerate(projected):
                if any(loads[region] > 0.0 for _, loads, _ in plan):
                    wanted.append(k)
                    segments.append([seg for walk, loads, work in plan for seg in ((0.0, walk), (loads[region], work))])
            if len(wanted) < len(plans):  # some plan leaves this region at rest
                segments.append([])
            peaks = plan_peaks(unit, segments, h, tail_max_s) if segments else []
            resting = peaks[-1] if len(wanted) < len(plans) else -math.inf
            loaded = dict(zip(wanted, peaks, strict=False))
            for k in range(len(plans)):
                out[k] = max(out[k], loaded.get(k, resting))
        return out

    def close(self) -> None:
        for unit in self.units.values():
            unit.close()
        self.units = {}


def _predict_tasks(unit: FatigueModel, plans: list[tuple]) -> list[list[float]]:
    """``unit.predict_tasks(plans)``, or for a unit without that batch call its ``predict_each`` per plan."""
    batch = getattr(unit, "predict_tasks", None)
    if batch is not None:
        return batch(plans)
    return [
        unit.predict_each([seg for walk, tl, work in plan for seg in ((0.0, walk), (tl, work))])[1::2] for plan in plans
    ]
