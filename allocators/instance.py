"""The winner-determination instance: bids on bundles of tasks as plain numpy arrays.

Bundles are stored in CSR form: the tasks of bid ``j`` are ``bid_tasks[bid_ptr[j]:bid_ptr[j + 1]]``. Every
other per-bid quantity is an array of length ``m``. The arrays are validated and frozen (read-only) on
construction, so allocators and the oracle can share one instance without copying it.

A bid may be a coalition's: several agents doing its tasks together (an operator and a robot on a collaborative
task). Its agents are a second CSR, ``bid_agents[bid_agent_ptr[j]:bid_agent_ptr[j + 1]]``, lead agent first
(``bid_agent[j]``, what every single-agent reader uses); the bid consumes its duration from every one of them.
On an instance without coalitions that CSR is the trivial one (``bid_agent_ptr`` = 0..m, ``bid_agents`` is
``bid_agent`` itself), shared rather than built, and ``has_coalitions`` is false.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from fatigue_auction.allocators import _kernels

# Relative slack when *checking* a capacity (an exact MIP returns durations summed to within its feasibility
# tolerance). Allocators themselves test ``used + duration <= capacity`` exactly.
CAPACITY_TOL = 1e-9


def _no_groups(m: int) -> np.ndarray:
    groups = np.full(m, -1, dtype=np.int64)
    groups.flags.writeable = False
    return groups


_NO_GROUPS = _no_groups(256)  # read-only: trusted instances share slices of it
_NO_GROUP_VIEWS = [_NO_GROUPS[:m] for m in range(257)]  # made once (a slice per round costs ~0.1 us)


def _trivial_agent_ptr(m: int) -> np.ndarray:
    """``bid_agent_ptr`` of an instance without coalitions (0..m: one agent per bid), read-only."""
    if m < len(_ONE_AGENT_PTRS):
        return _ONE_AGENT_PTRS[m]
    ptr = np.arange(m + 1, dtype=np.int64)
    ptr.flags.writeable = False
    return ptr


_ONE_AGENT_PTR = np.arange(257, dtype=np.int64)
_ONE_AGENT_PTR.flags.writeable = False
# Its read-only views 0..m, one per m <= 256, made once: every instance of that many bids without coalitions
# shares one (the twin builds a round's instance every 100 ms; a new slice each time costs ~0.1 us).
_ONE_AGENT_PTRS = [_ONE_AGENT_PTR[: m + 1] for m in range(257)]


class InstanceError(ValueError):
    """A winner-determination instance is malformed; the message names the bid or array."""


class Bid(NamedTuple):
    """One bid: ``agent`` offers ``value`` for doing all of ``tasks``.

    ``duration`` is what the bundle consumes of the agent's capacity (0 when capacities do not matter);
    ``xor`` ties bids into a group of which at most one wins (-1: no group). ``partners``: the other agents of
    a coalition bid (the agents doing the tasks together with ``agent``); the bid then consumes ``duration``
    of every one of them. Empty for a single agent's bid.
    """

    agent: int
    tasks: Sequence[int]
    value: float
    duration: float = 0.0
    xor: int = -1
    partners: Sequence[int] = ()

    @property
    def agents(self) -> tuple[int, ...]:
        """All the bid's agents, the lead agent first."""
        return (self.agent, *self.partners)


@dataclass(frozen=True, eq=False, init=False)
class WDPInstance:
    """Bids ``j = 0..m-1``: agent ``bid_agent[j]`` offers ``values[j]`` for the task bundle in CSR form.

    ``capacities[a]`` bounds the summed ``durations`` of the winning bids that name agent ``a`` (``inf``:
    unbounded). ``xor_group[j]`` is -1 or a group id; at most one bid per group wins. Group ids are renumbered
    to ``0..n_groups-1`` (keeping their order) so that allocators can index flags by group.

    ``bid_agent_ptr``/``bid_agents``: the agents of each bid in CSR form, ``bid_agent[j]`` first, then its
    coalition partners (no agent twice). Leave both out (None) for an instance without coalitions: the
    instance then holds the trivial CSR.

    The constructor takes array-likes (lists, tuples, arrays) and keeps validated read-only copies.
    """

    n_tasks: int
    n_agents: int
    bid_agent: np.ndarray
    bid_ptr: np.ndarray
    bid_tasks: np.ndarray
    values: np.ndarray
    durations: np.ndarray
    capacities: np.ndarray
    xor_group: np.ndarray
    bid_agent_ptr: np.ndarray
    bid_agents: np.ndarray

    # Whether some bid names more than one agent (not a field: the constructors set it when it is true).
    has_coalitions: ClassVar[bool] = False

    def _freeze(self, name: str, value: ArrayLike, dtype: type) -> np.ndarray:
        """``value`` as a read-only one-dimensional copy of type ``dtype``, set as field ``name``."""
        try:
            a: np.ndarray = np.array(value, dtype=dtype, copy=True)
        except (TypeError, ValueError) as exc:
            raise InstanceError(f"{name}: not convertible to {np.dtype(dtype).name} ({exc})") from None
        if a.ndim != 1:
            raise InstanceError(f"{name}: must be one-dimensional, got shape {a.shape}")
        a.flags.writeable = False
        object.__setattr__(self, name, a)
        return a

    # The dataclass's own __init__ would type the fields as what they are given; they take array-likes and
    # hold arrays, and the agent CSR is always there after construction.
    def __init__(
        self,
        n_tasks: int,
        n_agents: int,
        bid_agent: ArrayLike,
        bid_ptr: ArrayLike,
        bid_tasks: ArrayLike,
        values: ArrayLike,
        durations: ArrayLike,
        capacities: ArrayLike,
        xor_group: ArrayLike,
        bid_agent_ptr: ArrayLike | None = None,
        bid_agents: ArrayLike | None = None,
    ) -> None:
        if int(n_tasks) != n_tasks or n_tasks < 0:
            raise InstanceError(f"n_tasks must be a non-negative integer, got {n_tasks!r}")
        if int(n_agents) != n_agents or n_agents < 1:
            raise InstanceError(f"n_agents must be a positive integer, got {n_agents!r}")
        object.__setattr__(self, "n_tasks", int(n_tasks))
        object.__setattr__(self, "n_agents", int(n_agents))
        agent = self._freeze("bid_agent", bid_agent, np.int64)
        ptr = self._freeze("bid_ptr", bid_ptr, np.int64)
        tasks = self._freeze("bid_tasks", bid_tasks, np.int64)
        values = self._freeze("values", values, np.float64)
        durations = self._freeze("durations", durations, np.float64)
        caps = self._freeze("capacities", capacities, np.float64)
        m = agent.size
        for name, a in (("values", values), ("durations", durations), ("xor_group", xor_group)):
            if np.size(a) != m:
                raise InstanceError(f"{name}: length {np.size(a)} != number of bids {m}")
        if ptr.size != m + 1 or ptr[0] != 0 or ptr[-1] != tasks.size:
            raise InstanceError(f"bid_ptr: must have length m+1 = {m + 1}, start at 0, end at len(bid_tasks)")
        if caps.size != self.n_agents:
            raise InstanceError(f"capacities: length {caps.size} != n_agents {self.n_agents}")
        bad_cap = np.flatnonzero(np.isnan(caps) | (caps < 0))
        if bad_cap.size:
            a = int(bad_cap[0])
            raise InstanceError(f"agent {a}: capacity must be >= 0 (or inf), got {caps[a]}")

        sizes = np.diff(ptr)
        _first_bad(sizes <= 0, "empty bundle")
        _first_bad(
            (agent < 0) | (agent >= self.n_agents), lambda j: f"agent {agent[j]} out of range 0..{self.n_agents - 1}"
        )
        _first_bad(~np.isfinite(values) | (values <= 0), lambda j: f"value must be finite and > 0, got {values[j]}")
        _first_bad(
            ~np.isfinite(durations) | (durations < 0), lambda j: f"duration must be finite and >= 0, got {durations[j]}"
        )
        owner = np.repeat(np.arange(m), sizes)
        out = (tasks < 0) | (tasks >= self.n_tasks)
        if out.any():
            k = int(np.argmax(out))
            raise InstanceError(f"bid {owner[k]}: task {tasks[k]} out of range 0..{self.n_tasks - 1}")
        # A repeated task inside one bundle shows up as equal neighbours after sorting (bid, task) pairs.
        key = owner * max(self.n_tasks, 1) + tasks
        key.sort()
        dup = np.flatnonzero(key[1:] == key[:-1])
        if dup.size:
            bid, task = divmod(int(key[dup[0]]), max(self.n_tasks, 1))
            raise InstanceError(f"bid {bid}: task {task} repeated in the bundle")

        try:
            raw_groups = np.asarray(xor_group, dtype=np.int64)
        except (TypeError, ValueError) as exc:
            raise InstanceError(f"xor_group: not convertible to int64 ({exc})") from None
        _first_bad(raw_groups < -1, lambda j: f"xor group must be -1 (none) or >= 0, got {raw_groups[j]}")
        groups = np.full(m, -1, dtype=np.int64)
        member = raw_groups >= 0
        if member.any():
            _, groups[member] = np.unique(raw_groups[member], return_inverse=True)
        self._freeze("xor_group", groups, np.int64)
        self._check_agent_sets(agent, bid_agent_ptr, bid_agents)

    def _check_agent_sets(
        self, agent: np.ndarray, bid_agent_ptr: ArrayLike | None, bid_agents: ArrayLike | None
    ) -> None:
        """Validate and set (or, when both are None, share the trivial) ``bid_agent_ptr`` and ``bid_agents``."""
        m = agent.size
        if bid_agent_ptr is None and bid_agents is None:
            object.__setattr__(self, "bid_agent_ptr", _trivial_agent_ptr(m))
            object.__setattr__(self, "bid_agents", agent)
            return
        if bid_agent_ptr is None or bid_agents is None:
            raise InstanceError("bid_agent_ptr and bid_agents: give both (the agents of each bid) or neither")
        aptr = self._freeze("bid_agent_ptr", bid_agent_ptr, np.int64)
        agents = self._freeze("bid_agents", bid_agents, np.int64)
        if aptr.size != m + 1 or aptr[0] != 0 or aptr[-1] != agents.size:
            raise InstanceError(f"bid_agent_ptr: must have length m+1 = {m + 1}, start at 0, end at len(bid_agents)")
        counts = np.diff(aptr)
        _first_bad(counts <= 0, "no agent (bid_agent_ptr must give every bid at least its lead agent)")
        owner = np.repeat(np.arange(m), counts)
        out = (agents < 0) | (agents >= self.n_agents)
        if out.any():
            k = int(np.argmax(out))
            raise InstanceError(f"bid {owner[k]}: agent {agents[k]} out of range 0..{self.n_agents - 1}")
        _first_bad(
            agents[aptr[:-1]] != agent,
            lambda j: (
                f"bid_agents must list the lead agent bid_agent[j] = {agent[j]} first, got "
                f"{agents[aptr[j] : aptr[j + 1]].tolist()}"
            ),
        )
        key = owner * self.n_agents + agents
        key.sort()
        dup = np.flatnonzero(key[1:] == key[:-1])
        if dup.size:
            bid, a = divmod(int(key[dup[0]]), self.n_agents)
            raise InstanceError(f"bid {bid}: agent {a} named twice in the coalition")
        vars(self)["has_coalitions"] = bool(agents.size > m)

    # ----------------------------------------------------------------------------------------- constructors
    @classmethod
    def from_bids(
        cls,
        n_tasks: int,
        bids: Iterable[Bid | tuple],
        capacities: Sequence[float] | None = None,
        n_agents: int | None = None,
    ) -> WDPInstance:
        """Build an instance from ``(agent, tasks, value[, duration[, xor[, partners]]])`` tuples (or
        :class:`Bid`); ``partners`` makes a coalition bid.

        ``n_agents`` defaults to ``len(capacities)``, else to one more than the largest agent index.
        ``capacities=None`` means no agent has a capacity limit.
        """
        parsed: list[Bid] = []
        for j, b in enumerate(bids):
            try:
                parsed.append(b if isinstance(b, Bid) else Bid(*b))
                len(parsed[-1].partners)
            except TypeError:
                raise InstanceError(
                    f"bid {j}: expected (agent, tasks, value[, duration[, xor[, partners]]]), got {b!r}"
                ) from None
        if n_agents is None:
            n_agents = (
                len(capacities) if capacities is not None else 1 + max((max(b.agents) for b in parsed), default=0)
            )
        caps = np.full(n_agents, np.inf) if capacities is None else capacities
        sizes = [len(b.tasks) for b in parsed]
        agent_ptr: ArrayLike | None = None
        agents: ArrayLike | None = None
        if any(len(b.partners) for b in parsed):
            agent_ptr = np.concatenate([[0], np.cumsum([1 + len(b.partners) for b in parsed])])
            agents = [a for b in parsed for a in b.agents]
        return cls(
            n_tasks=n_tasks,
            n_agents=n_agents,
            bid_agent=[b.agent for b in parsed],
            bid_ptr=np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]),
            bid_tasks=np.fromiter((t for b in parsed for t in b.tasks), dtype=np.int64, count=sum(sizes)),
            values=[b.value for b in parsed],
            durations=[b.duration for b in parsed],
            capacities=caps,
            xor_group=[b.xor for b in parsed],
            bid_agent_ptr=agent_ptr,
            bid_agents=agents,
        )

    @classmethod
    def trusted(
        cls,
        n_tasks: int,
        n_agents: int,
        bid_agent: np.ndarray,
        bid_ptr: np.ndarray,
        bid_tasks: np.ndarray,
        values: np.ndarray,
        durations: np.ndarray,
        capacities: np.ndarray,
        *,
        frozen: bool = False,
        bid_agent_ptr: np.ndarray | None = None,
        bid_agents: np.ndarray | None = None,
    ) -> WDPInstance:
        """An instance without xor groups from arrays that are valid by construction (the twin's auction
        rounds build them so), frozen in place without copies or checks; ``frozen`` says that they are
        read-only already (the round builder's views of read-only buffers), so not even their flags are set.

        The caller guarantees what the validating constructor checks: one-dimensional int64 ``bid_agent``,
        ``bid_ptr``, ``bid_tasks`` and float64 ``values``, ``durations``, ``capacities`` of consistent lengths,
        non-empty bundles without repeated tasks, indices in range, values finite and > 0, durations finite
        and >= 0, capacities >= 0. On the round sizes of the twin (a few bids) the checks cost several times
        what the greedy allocator does, and they would run every 100 ms on arrays that cannot be wrong.
        ``bid_agent_ptr``/``bid_agents`` (int64, both or neither): the agents of coalition bids, as the
        validating constructor takes them (lead agent first, every bid at least one agent, none twice).
        """
        if not frozen:
            for a in (bid_agent, bid_ptr, bid_tasks, values, durations, capacities, bid_agent_ptr, bid_agents):
                if a is not None and a.flags.writeable:  # views of a read-only array are read-only already
                    a.flags.writeable = False
        m = bid_agent.size
        inst = object.__new__(cls)
        # The fields straight into the instance's dict: a frozen dataclass refuses attribute assignment. No xor
        # groups: n_groups (a cached property, which reads the dict first) is 0 without a pass over them. The
        # trivial agent CSR and the empty groups are shared read-only views (has_coalitions: the class's False).
        small = m <= 256
        fields = vars(inst)
        fields.update(
            bid_agent=bid_agent,
            bid_ptr=bid_ptr,
            bid_tasks=bid_tasks,
            values=values,
            durations=durations,
            capacities=capacities,
            n_tasks=n_tasks,
            n_agents=n_agents,
            xor_group=_NO_GROUP_VIEWS[m] if small else _no_groups(m),
            n_groups=0,
            bid_agent_ptr=_ONE_AGENT_PTRS[m] if small else _trivial_agent_ptr(m),
            bid_agents=bid_agent,
        )
        if bid_agents is not None:
            fields.update(bid_agent_ptr=bid_agent_ptr, bid_agents=bid_agents, has_coalitions=bid_agents.size > m)
        return inst

    def subset(self, keep: np.ndarray) -> WDPInstance:
        """The instance with only the bids ``j`` where ``keep[j]`` (renumbered in order; the same tasks, agents
        and capacities): e.g. the bids a shield admits."""
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (self.n_bids,):
            raise InstanceError(f"keep: needs one flag per bid ({self.n_bids}), got shape {keep.shape}")
        js = np.flatnonzero(keep)
        sizes = np.diff(self.bid_ptr)[js]
        agent_ptr: np.ndarray | None = None
        agents: np.ndarray | None = None
        if self.has_coalitions:
            counts = np.diff(self.bid_agent_ptr)[js]
            agent_ptr = np.concatenate([[0], np.cumsum(counts)])
            agents = np.concatenate([self.agents_of(j) for j in js.tolist()]) if js.size else np.zeros(0, np.int64)
        return WDPInstance(
            n_tasks=self.n_tasks,
            n_agents=self.n_agents,
            bid_agent=self.bid_agent[js],
            bid_ptr=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
            bid_tasks=np.concatenate([self.bundle(j) for j in js.tolist()]) if js.size else np.zeros(0, np.int64),
            values=self.values[js],
            durations=self.durations[js],
            capacities=self.capacities,
            xor_group=self.xor_group[js],
            bid_agent_ptr=agent_ptr,
            bid_agents=agents,
        )

    # ------------------------------------------------------------------------------------------- accessors
    @property
    def n_bids(self) -> int:
        return int(self.bid_agent.size)

    @property
    def bundle_sizes(self) -> np.ndarray:
        return np.diff(self.bid_ptr)

    @cached_property  # the arrays are frozen; allocators and the oracle ask for it on every call
    def n_groups(self) -> int:
        return int(self.xor_group.max(initial=-1)) + 1

    def bundle(self, j: int) -> np.ndarray:
        return self.bid_tasks[self.bid_ptr[j] : self.bid_ptr[j + 1]]

    @property
    def kernel_agents(self) -> tuple[np.ndarray | None, np.ndarray]:
        """``(aptr, agents)`` as the compiled kernels take them: ``(bid_agent_ptr, bid_agents)``, or
        ``(None, bid_agent)`` without coalitions (the kernels' single-agent specialisation)."""
        return (self.bid_agent_ptr, self.bid_agents) if self.has_coalitions else (None, self.bid_agent)

    def agents_of(self, j: int) -> np.ndarray:
        """The agents of bid ``j``, the lead agent ``bid_agent[j]`` first."""
        return self.bid_agents[self.bid_agent_ptr[j] : self.bid_agent_ptr[j + 1]]

    def bids(self) -> list[Bid]:
        """The bids back as tuples (for printing, tests and file writers); ``partners`` as a tuple."""
        partners = [()] * self.n_bids
        if self.has_coalitions:
            partners = [tuple(self.agents_of(j)[1:].tolist()) for j in range(self.n_bids)]
        return [
            Bid(
                int(self.bid_agent[j]),
                self.bundle(j).tolist(),
                float(self.values[j]),
                float(self.durations[j]),
                int(self.xor_group[j]),
                partners[j],
            )
            for j in range(self.n_bids)
        ]

    def agent_usage(self, winners: np.ndarray) -> np.ndarray:
        """Per agent, the summed durations of the bids in ``winners`` that name it."""
        w = np.asarray(winners, dtype=np.int64)
        if not self.has_coalitions:
            return np.bincount(self.bid_agent[w], weights=self.durations[w], minlength=self.n_agents)
        named = np.concatenate([self.agents_of(j) for j in w]) if w.size else np.zeros(0, np.int64)
        weights = np.repeat(self.durations[w], np.diff(self.bid_agent_ptr)[w])
        return np.bincount(named, weights=weights, minlength=self.n_agents)

    def welfare(self, winners: np.ndarray) -> float:
        return float(self.values[np.asarray(winners, dtype=np.int64)].sum())

    def is_feasible(self, winners: np.ndarray) -> bool:
        """Whether ``violations(winners)`` is empty, in one compiled call (no messages built)."""
        w = np.asarray(winners, dtype=np.int64)
        if self.has_coalitions:
            return bool(
                _kernels.is_feasible_coalitions(
                    w,
                    self.bid_ptr,
                    self.bid_tasks,
                    self.bid_agent_ptr,
                    self.bid_agents,
                    self.durations,
                    self.capacities,
                    self.xor_group,
                    self.n_tasks,
                    self.n_groups,
                    CAPACITY_TOL,
                )
            )
        return bool(
            _kernels.is_feasible(
                w,
                self.bid_ptr,
                self.bid_tasks,
                self.bid_agent,
                self.durations,
                self.capacities,
                self.xor_group,
                self.n_tasks,
                self.n_groups,
                CAPACITY_TOL,
            )
        )

    def violations(self, winners: np.ndarray) -> list[str]:
        """Why ``winners`` is not a feasible allocation (an empty list when it is)."""
        w = np.asarray(winners, dtype=np.int64)
        problems: list[str] = []
        if w.size and (w.min() < 0 or w.max() >= self.n_bids):
            return [f"bid index out of range 0..{self.n_bids - 1}"]
        if np.unique(w).size != w.size:
            problems.append("a bid is listed twice")
        covered = np.concatenate([self.bundle(j) for j in w]) if w.size else np.zeros(0, np.int64)
        counts = np.bincount(covered, minlength=self.n_tasks)
        for t in np.flatnonzero(counts > 1):
            problems.append(f"task {t} won {counts[t]} times")
        used = self.agent_usage(w)
        for a in range(self.n_agents):
            cap = self.capacities[a]
            if used[a] > cap + CAPACITY_TOL * max(1.0, cap if math.isfinite(cap) else 0.0):
                problems.append(f"agent {a} uses {used[a]} > capacity {cap}")
        g = self.xor_group[w]
        g = g[g >= 0]
        for grp in np.flatnonzero(np.bincount(g, minlength=self.n_groups) > 1):
            problems.append(f"xor group {grp} has more than one winner")
        return problems


def _first_bad(mask: np.ndarray, what) -> None:
    """Raise naming the first bid where ``mask`` holds; ``what`` is a message or a function of the bid."""
    if mask.any():
        j = int(np.argmax(mask))
        raise InstanceError(f"bid {j}: {what(j) if callable(what) else what}")
