"""The allocation methods by name: the auction's, the rules', the plugged ones (``module:function`` or an
installed entry point, ``allocators/plugged.py``), and the one check of a name (with or without the shield's
suffix) that the episode, the command line, sensitivity and experiments share."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from fatigue_auction.allocators.plugged import (
    GROUP,
    Plugged,
    PluggedAllocatorError,
    entry_points,
    is_plugged,
    plug,
    plug_target,
)
from fatigue_auction.twin.shield import SUFFIX as SHIELD_SUFFIX
from fatigue_auction.twin.shield import split_method

METHODS = ("baseline", "fastest", "threshold", "paper", "los", "local_search", "lp_greedy", "exact")
RULES = ("baseline", "fastest", "threshold")  # the rule-based methods (allocators/baseline.py, rules.py)
GREEDY = ("paper", "los", "local_search")  # run and logged on every round, whatever the method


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
