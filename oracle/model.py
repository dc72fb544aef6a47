"""The winner-determination integer program as column-wise (CSC) arrays for HiGHS.

    maximise   sum_j b_j x_j
    subject to sum_{j: t in S_j} x_j      <= 1      for each task t
               sum_{j: a in A_j} d_j x_j   <= C_a   for each agent a with a finite capacity
               sum_{j in group g} x_j      <= 1      for each xor group g
               x_j in {0, 1}

A_j is bid j's set of agents: its one agent, or a coalition's (an operator and a robot doing the tasks
together), whose bid then has its duration in the capacity row of every one of them.

Rows that cannot bind are left out (a task in at most one bundle, an agent whose bids all fit, a group with
one bid): x_j <= 1 already implies them, and with presolve off HiGHS would otherwise carry them through
every LP. Which agents' rows can bind depends on the values, though; a model that is kept and only updated
from round to round (``HighsOracle``'s LP) asks for every agent's row instead (``all_capacity_rows``), so its
rows depend on the instance's structure alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fatigue_auction.allocators.instance import WDPInstance


@dataclass(frozen=True)
class IPArrays:
    """Constraint matrix in CSC form (``start``, ``index``, ``value``) with its row upper bounds."""

    start: np.ndarray
    index: np.ndarray
    value: np.ndarray
    row_upper: np.ndarray
    capacity_agents: np.ndarray  # the agents with a capacity row, in row order ...
    capacity_row0: int  # ... from this row on

    @property
    def n_rows(self) -> int:
        return int(self.row_upper.size)


def ip_arrays(inst: WDPInstance, all_capacity_rows: bool = False) -> IPArrays:
    """The model's arrays; ``all_capacity_rows``: a capacity row for every agent with a bid of positive
    duration (capacity ``inf`` included), not only for those whose bids may not all fit."""
    m = inst.n_bids
    owner = np.repeat(np.arange(m), inst.bundle_sizes)
    cover = np.bincount(inst.bid_tasks, minlength=inst.n_tasks)
    shared = cover > 1
    task_row = np.cumsum(shared) - 1
    keep = shared[inst.bid_tasks]
    cols = [owner[keep]]
    rows = [task_row[inst.bid_tasks[keep]]]
    vals = [np.ones(int(keep.sum()))]
    upper = [np.ones(int(shared.sum()))]
    n_rows = upper[0].size

    capacity_row0 = n_rows
    # (bid, agent) pairs: one per bid, or one per agent of a coalition bid.
    if inst.has_coalitions:
        bid_of = np.repeat(np.arange(m), np.diff(inst.bid_agent_ptr))
        named, named_dur = inst.bid_agents, inst.durations[bid_of]
    else:
        bid_of, named, named_dur = None, inst.bid_agent, inst.durations
    if all_capacity_rows:
        binding = np.unique(named[named_dur > 0])
    else:
        demand = np.bincount(named, weights=named_dur, minlength=inst.n_agents)
        binding = np.flatnonzero(demand > inst.capacities)
    if binding.size:
        cap_row = np.full(inst.n_agents, -1)
        cap_row[binding] = n_rows + np.arange(binding.size)
        k = np.flatnonzero((cap_row[named] >= 0) & (named_dur > 0))
        cols.append(k if bid_of is None else bid_of[k])
        rows.append(cap_row[named[k]])
        vals.append(named_dur[k])
        upper.append(inst.capacities[binding])
        n_rows += binding.size

    sizes = np.bincount(inst.xor_group[inst.xor_group >= 0], minlength=inst.n_groups)
    multi = sizes > 1
    if multi.any():
        grp_row = np.where(multi, n_rows + np.cumsum(multi) - 1, -1)
        j = np.flatnonzero(inst.xor_group >= 0)
        j = j[multi[inst.xor_group[j]]]
        cols.append(j)
        rows.append(grp_row[inst.xor_group[j]])
        vals.append(np.ones(j.size))
        upper.append(np.ones(int(multi.sum())))

    col = np.concatenate(cols)
    by_col = np.argsort(col, kind="stable")
    start = np.zeros(m + 1, np.int32)
    np.cumsum(np.bincount(col, minlength=m), out=start[1:])
    return IPArrays(
        start=start,
        index=np.concatenate(rows)[by_col].astype(np.int32),
        value=np.concatenate(vals)[by_col].astype(np.float64),
        row_upper=np.concatenate(upper).astype(np.float64),
        capacity_agents=binding,
        capacity_row0=capacity_row0,
    )
