"""The WDP instance: CSR arrays, the tuple constructor, and validation errors that name the bid."""

import math

import numpy as np
import pytest

from fatigue_auction.allocators import Bid, InstanceError, WDPInstance


def test_from_bids_builds_csr_arrays():
    inst = WDPInstance.from_bids(
        4, [(0, [2, 0], 3.0), (1, [1], 1.5, 2.0), Bid(1, [3, 1], 4.0, 1.0, 7)], capacities=[math.inf, 2.5]
    )
    assert inst.n_bids == 3 and inst.n_agents == 2 and inst.n_tasks == 4
    assert inst.bid_ptr.tolist() == [0, 2, 3, 5]
    assert inst.bid_tasks.tolist() == [2, 0, 1, 3, 1]
    assert inst.bid_agent.tolist() == [0, 1, 1]
    assert inst.durations.tolist() == [0.0, 2.0, 1.0]
    assert inst.xor_group.tolist() == [-1, -1, 0]  # group ids renumbered from 0
    assert inst.bundle(2).tolist() == [3, 1]
    assert inst.bundle_sizes.tolist() == [2, 1, 2]
    assert inst.bids()[2] == Bid(1, [3, 1], 4.0, 1.0, 0)


def test_arrays_are_read_only_copies():
    tasks = np.array([0, 1])
    inst = WDPInstance(2, 1, [0], [0, 2], tasks, [1.0], [0.0], [math.inf], [-1])
    tasks[0] = 1
    assert inst.bid_tasks.tolist() == [0, 1]
    with pytest.raises(ValueError):
        inst.values[0] = 5.0


def test_xor_labels_keep_their_order_when_renumbered():
    inst = WDPInstance.from_bids(3, [(0, [0], 1.0, 0.0, 40), (0, [1], 1.0, 0.0, 5), (0, [2], 1.0, 0.0, 40)])
    assert inst.xor_group.tolist() == [1, 0, 1] and inst.n_groups == 2


def test_no_bids_is_a_valid_instance():
    inst = WDPInstance.from_bids(3, [])
    assert inst.n_bids == 0 and inst.n_agents == 1 and inst.violations([]) == []


@pytest.mark.parametrize(
    "bids, caps, needle",
    [
        ([(0, [0], 1.0), (0, [], 1.0)], None, "bid 1: empty bundle"),
        ([(0, [0, 2, 0], 1.0)], None, "bid 0: task 0 repeated"),
        ([(0, [0], 1.0), (0, [1], 1.0), (0, [3], 1.0)], None, "bid 2: task 3 out of range 0..2"),
        ([(0, [0], 1.0), (0, [-1], 1.0)], None, "bid 1: task -1 out of range"),
        ([(0, [0], 0.0)], None, "bid 0: value must be finite and > 0"),
        ([(0, [0], 1.0), (0, [1], -2.0)], None, "bid 1: value must be finite and > 0, got -2.0"),
        ([(0, [0], math.nan)], None, "bid 0: value must be finite"),
        ([(0, [0], math.inf)], None, "bid 0: value must be finite"),
        ([(0, [0], 1.0, -1.0)], None, "bid 0: duration must be finite and >= 0"),
        ([(0, [0], 1.0, math.inf)], None, "bid 0: duration must be finite"),
        ([(0, [0], 1.0), (2, [1], 1.0)], [1.0, 1.0], "bid 1: agent 2 out of range 0..1"),
        ([(0, [0], 1.0, 0.0, -3)], None, "bid 0: xor group must be -1 (none) or >= 0"),
        ([(0, [0], 1.0)], [-1.0], "agent 0: capacity must be >= 0"),
        ([(0, [0])], None, "bid 0: expected (agent, tasks, value"),
    ],
)
def test_validation_names_the_bid(bids, caps, needle):
    with pytest.raises(InstanceError, match=None) as err:
        WDPInstance.from_bids(3, bids, capacities=caps)
    assert needle in str(err.value)


def test_inconsistent_array_lengths_are_named():
    with pytest.raises(InstanceError, match="values: length 2 != number of bids 1"):
        WDPInstance(2, 1, [0], [0, 1], [0], [1.0, 2.0], [0.0], [math.inf], [-1])
    with pytest.raises(InstanceError, match="bid_ptr"):
        WDPInstance(2, 1, [0], [0, 2], [0], [1.0], [0.0], [math.inf], [-1])
    with pytest.raises(InstanceError, match="capacities: length 2 != n_agents 1"):
        WDPInstance(2, 1, [0], [0, 1], [0], [1.0], [0.0], [1.0, 1.0], [-1])


def test_violations_name_each_broken_constraint():
    inst = WDPInstance.from_bids(
        3, [(0, [0, 1], 2.0, 2.0, 0), (0, [1], 1.0, 1.0), (1, [2], 1.0, 3.0, 0)], capacities=[2.5, 2.0]
    )
    assert inst.violations([0]) == []
    problems = inst.violations([0, 1, 2])
    assert "task 1 won 2 times" in problems
    assert "agent 0 uses 3.0 > capacity 2.5" in problems
    assert "agent 1 uses 3.0 > capacity 2.0" in problems
    assert "xor group 0 has more than one winner" in problems
    assert inst.violations([0, 0]) == [
        "a bid is listed twice",
        "task 0 won 2 times",
        "task 1 won 2 times",
        "agent 0 uses 4.0 > capacity 2.5",
        "xor group 0 has more than one winner",
    ]
    assert inst.violations([5]) == ["bid index out of range 0..2"]
