"""Plugged allocators (``allocators/plugged.py``): what the check before use refuses, each case naming the
function; a package's entry point with its version from a dist-info folder on a temporary path."""

from __future__ import annotations

import hashlib
import itertools
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from fatigue_auction.allocators import ALLOCATORS, Allocation, WDPInstance, paper
from fatigue_auction.allocators.plugged import (
    PluggedAllocatorError,
    allocators_named,
    check_instances,
    checked,
    label_of,
    plug,
)
from fatigue_auction.twin.methods import check_method, plugged_methods

_names = itertools.count()


@pytest.fixture
def module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[str], str]]:
    """Write Python source as a module of a fresh name on a temporary ``sys.path`` entry; returns its name."""
    monkeypatch.syspath_prepend(str(tmp_path))

    def write(source: str) -> str:
        name = f"user_alloc_{next(_names)}"
        (tmp_path / f"{name}.py").write_text(
            "import numpy as np\nfrom fatigue_auction.allocators import Allocation, paper\n\n" + textwrap.dedent(source)
        )
        return name

    yield write
    plug.cache_clear()


def refused(target: str) -> str:
    with pytest.raises(PluggedAllocatorError) as info:
        plug(target)
    return str(info.value)


def test_a_good_allocator_is_plugged_by_its_label_with_its_source_hash(module, tmp_path):
    name = module("def mine(inst):\n    return paper(inst)\n")
    p = plug(f"{name}:mine")
    assert (p.label, p.target, p.import_root) == (f"{name}.mine", f"{name}:mine", str(tmp_path.resolve()))
    assert p.source_sha256 == hashlib.sha256((tmp_path / f"{name}.py").read_bytes()).hexdigest()
    assert p.record()["distribution"] == "" and p.record()["version"] == ""  # a loose module: no package
    inst = check_instances()[1][1]
    assert p.allocate(inst).winners.tolist() == paper(inst).winners.tolist()
    assert plugged_methods(["paper", f"{name}:mine+shield"])[0] == ["paper", f"{name}.mine+shield"]


def test_not_found(module):
    name = module("def mine(inst):\n    return paper(inst)\n")
    assert "cannot import module 'no_such_module_xyz'" in refused("no_such_module_xyz:f")
    assert f"allocator '{name}:yours': module '{name}' has no 'yours'" in refused(f"{name}:yours")
    with pytest.raises(ValueError, match=r"unknown method 'no_such_name'.*entry point in the group"):
        check_method("no_such_name")


def test_wrong_signature_and_not_a_function(module):
    name = module("def two(inst, extra):\n    return paper(inst)\nLIMIT = 3\n")
    assert "wrong signature two(inst, extra): it must take one argument, the WDPInstance" in refused(f"{name}:two")
    assert "'LIMIT' is a int, not a function" in refused(f"{name}:LIMIT")


def test_an_exception_on_the_check_instance_is_named(module):
    name = module("def broken(inst):\n    return 1 / 0\n")
    expected = f"allocator {name}:broken raised on the one-bid check instance: ZeroDivisionError: division by zero"
    assert refused(f"{name}:broken") == expected


def test_an_infeasible_allocation_of_the_check_instance_is_refused(module):
    # Every bid whose tasks are free, highest value first: the human's two best bids overrun its 10 s.
    name = module(
        """
        def ignores_horizon(inst):
            taken, free = [], np.ones(inst.n_tasks, bool)
            for j in np.argsort(-inst.values, kind="stable"):
                if free[inst.bundle(j)].all():
                    free[inst.bundle(j)] = False
                    taken.append(int(j))
            return Allocation(np.array(taken), float(inst.values[taken].sum()))
        """
    )
    message = refused(f"{name}:ignores_horizon")
    assert f"allocator {name}:ignores_horizon on the check instance of a round: infeasible allocation" in message
    assert "agent 0 uses 12.0 > capacity 10.0" in message


def test_foreign_bids_wrong_welfare_and_other_answers_are_refused(module):
    name = module(
        """
        def foreign(inst):
            return Allocation(np.array([inst.n_bids]), 1.0)
        def inflated(inst):
            a = paper(inst)
            return Allocation(a.winners, a.welfare + 1.0)
        def a_list(inst):
            return [0]
        def floats(inst):
            return Allocation(np.array([0.0]), float(inst.values[0]))
        """
    )
    assert "foreign allocation: bid index 1 is not a bid of this instance (bids 0..0)" in refused(f"{name}:foreign")
    assert "reports welfare 2.0, but its winners' bids sum to 1.0" in refused(f"{name}:inflated")
    assert "returned list, not an Allocation (winners, welfare)" in refused(f"{name}:a_list")
    assert "winners must be a one-dimensional array of bid indices" in refused(f"{name}:floats")


def test_a_nondeterministic_allocator_is_refused(module):
    name = module(
        """
        CALLS = []
        def flaky(inst):
            CALLS.append(1)
            return Allocation(np.array([], dtype=np.int64), 0.0) if len(CALLS) % 2 else paper(inst)
        """
    )
    assert "gives different allocations of the one-bid check instance ([], then [0])" in refused(f"{name}:flaky")


def test_checked_sorts_and_recomputes_a_good_answer():
    inst = WDPInstance.from_bids(3, [(0, [0], 1.0), (1, [1, 2], 2.5), (0, [2], 0.5)])
    got = checked(inst, Allocation(np.array([1, 0]), 3.5))
    assert got.winners.tolist() == [0, 1] and got.welfare == 3.5
    with pytest.raises(PluggedAllocatorError, match=r"infeasible allocation \(winners \[1, 2\]\): task 2 won 2 times"):
        checked(inst, Allocation(np.array([1, 2]), 3.0))


def test_the_check_instances_hold_every_constraint_a_round_has():
    """Each kind of constraint excludes some pair of bids of the check instance of a round (by hand)."""
    inst = dict(check_instances())["the check instance of a round"]
    assert inst.has_coalitions and inst.n_groups == 1
    assert not inst.is_feasible(np.array([0, 1]))  # human over its horizon (12 > 10)
    assert not inst.is_feasible(np.array([3, 4]))  # an XOR pair
    assert not inst.is_feasible(np.array([5, 6]))  # robot 2 over its 5 s (4 + 2), through the joint bid
    assert inst.is_feasible(np.array([5])) and inst.is_feasible(np.array([6]))
    assert not inst.is_feasible(np.array([2, 0]))  # overlapping bundles
    assert inst.is_feasible(np.array([0, 3, 6])) and inst.is_feasible(paper(inst).winners)


def write_distribution(site: Path, name: str, version: str, module: str, entry: str, source: str) -> None:
    """An installed package as pip leaves it: the module and a ``NAME-VERSION.dist-info`` with its entry point."""
    (site / f"{module}.py").write_text(source)
    info = site / f"{name}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[fatigue_auction.allocators]\n{entry} = {module}:best\n")
    (info / "top_level.txt").write_text(f"{module}\n")
    (info / "RECORD").write_text("")


def test_an_entry_point_registers_a_name_with_its_package_and_version(tmp_path, monkeypatch):
    write_distribution(
        tmp_path,
        "market-rules",
        "1.2.3",
        "market_rules_alloc",
        "market_best",
        "from fatigue_auction.allocators import los\n\ndef best(inst):\n    return los(inst)\n",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        check_method("market_best+shield")
        p = plug("market_best")
        assert (p.label, p.target) == ("market_best", "market_rules_alloc:best")
        assert (p.distribution, p.version) == ("market-rules", "1.2.3")
        chosen = allocators_named(["paper", "market_best"], ALLOCATORS)
        assert list(chosen) == ["paper", "market_best"]
        inst = check_instances()[1][1]
        assert chosen["market_best"](inst).welfare == ALLOCATORS["los"](inst).welfare
    finally:
        plug.cache_clear()


def test_an_entry_point_may_not_take_a_built_in_name(tmp_path, monkeypatch):
    write_distribution(tmp_path, "shadow", "0.1", "shadow_alloc", "los", "def best(inst):\n    return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    check_method("los")  # the built-in, never the entry point
    assert plugged_methods(["los"])[0] == ["los"]


def test_labels_name_files():
    assert label_of("mypkg.alloc:greedy") == "mypkg.alloc.greedy"
    assert label_of("mypkg.alloc:Rules.greedy") == "mypkg.alloc.Rules.greedy"
