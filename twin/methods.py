"""The allocation methods by name: the auction's, the rules', the plugged ones (``module:function`` or an
installed entry point, ``allocators/plugged.py``), and the one check of a name (with or without the shield's
suffix) that the episode, the command line, sensitivity and experiments share."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from fatigue_auction.allocators.bids import BarrierConfig, BidConfig, FatigueBarrier
from fatigue_auction.allocators.plugged import (
    GROUP,
    Plugged,
    PluggedAllocatorError,
    entry_points,
    is_plugged,
    plug,
    plug_target,
)
from fatigue_auction.twin.scenario import Scenario, ScenarioError
from fatigue_auction.twin.semaphore import SemaphoreConfig
from fatigue_auction.twin.shield import SUFFIX as SHIELD_SUFFIX
from fatigue_auction.twin.shield import ShieldConfig, split_method

METHODS = ("baseline", "fastest", "threshold", "paper", "los", "local_search", "lp_greedy", "exact", "paper_barrier")
RULES = ("baseline", "fastest", "threshold")  # the rule-based methods (allocators/baseline.py, rules.py)
GREEDY = ("paper", "los", "local_search")  # run and logged on every round, whatever the method
# Methods that run another method's allocator on rounds they price their own way: the method -> the allocator.
# paper_barrier: paper's greedy on bids whose fatigue term adds the [barrier] cost (allocators/bids.py).
PRICED = {"paper_barrier": "paper"}
BARRIER = ("paper_barrier",)  # the methods whose human bids carry the fatigue barrier


def allocator_of(method: str) -> str:
    """The allocator a built-in auction method runs (its own name, or the one ``PRICED`` names)."""
    return PRICED.get(method, method)


def barrier_of(scenario: Scenario, method: str) -> FatigueBarrier | None:
    """The fatigue barrier of ``method`` (without the shield's suffix) in ``scenario``: its [barrier] section up
    to the shield's limit (shield.threshold - shield.margin, whether or not the shield is on), or None for a
    method without one. A :class:`ScenarioError` naming the key for an onset at or above the limit, or bids of
    the paper's literal model (which price no look-ahead)."""
    if method not in BARRIER:
        return None
    config = scenario.section("barrier", BarrierConfig)
    if scenario.section("bids", BidConfig).model != "fatigue_aware":
        raise ScenarioError(
            f"{scenario.source}: bids.model: the {method} method prices the fatigue_aware model's look-ahead, "
            f"got '{scenario.data['bids']['model']}'"
        )
    limit = scenario.section("shield", ShieldConfig).limit(scenario.section("semaphore", SemaphoreConfig).red_min)
    try:
        return config.at(limit)
    except ValueError as exc:
        raise ScenarioError(f"{scenario.source}: barrier.{exc}") from None


def check_method(name: str, plugged: Mapping[str, str] | None = None) -> None:
    """A ValueError for a name that is not one of ``METHODS``, the label of a ``plugged`` allocator (label ->
    ``module:function``, as a campaign's episodes get them) or a plugged allocator that imports and passes its
    checks (:func:`~fatigue_auction.allocators.plugged.plug`), with or without the shield's suffix."""
    base = split_method(name)[0]
    if base in METHODS or (plugged and base in plugged):
        return
    if is_plugged(base) or base in entry_points():
        plug(base)  # (a PluggedAllocatorError is a ValueError naming the function)
        return
    raise ValueError(
        f"unknown method '{name}' (known: {', '.join(METHODS)}, each also with {SHIELD_SUFFIX}; or a plugged "
        f"allocator: module:function, or the name of an entry point in the group {GROUP})"
    )


def check_methods(names: Sequence[str]) -> None:
    """A ValueError unless ``names`` holds at least one method and each is known (:func:`check_method`)."""
    if not names:
        raise ValueError("no method given")
    for name in names:
        check_method(name)


def plugged_methods(names: Sequence[str]) -> tuple[list[str], dict[str, Plugged]]:
    """``names`` as the results name them (a plugged allocator by its label, the shield's suffix kept), and
    the plugged allocators among them by label, each imported and checked."""
    labels: list[str] = []
    found: dict[str, Plugged] = {}
    for name in names:
        base, shielded = split_method(name)
        if base in METHODS:
            labels.append(name)
            continue
        p = plug(base)
        if p.label in METHODS:
            raise PluggedAllocatorError(f"allocator {p.title}: its name '{p.label}' is a built-in method's")
        found[p.label] = p
        labels.append(p.label + (SHIELD_SUFFIX if shielded else ""))
    return labels, found


def plugged_allocator(method: str, plugged: Mapping[str, str] | None = None) -> Plugged | None:
    """The plugged allocator of an episode's ``method`` (without the shield's suffix), None for a built-in
    one: by its label in ``plugged`` (label -> ``module:function``, a campaign's), else by its own name."""
    if method in METHODS:
        return None
    if plugged and method in plugged:
        return plug_target(method, plugged[method])
    return plug(method)
