"""The allocation methods by name: the auction's, the rules', and the one check of a name (with or without the
shield's suffix) that the episode, the command line, sensitivity and experiments share."""

from __future__ import annotations

from collections.abc import Sequence

from fatigue_auction.twin.shield import SUFFIX as SHIELD_SUFFIX
from fatigue_auction.twin.shield import split_method

METHODS = ("baseline", "fastest", "threshold", "paper", "los", "local_search", "lp_greedy", "exact")
RULES = ("baseline", "fastest", "threshold")  # the rule-based methods (allocators/baseline.py, rules.py)
GREEDY = ("paper", "los", "local_search")  # run and logged on every round, whatever the method


def check_method(name: str) -> None:
    """A ValueError for a name that is not one of ``METHODS``, with or without the shield's suffix."""
    if split_method(name)[0] not in METHODS:
        raise ValueError(f"unknown method '{name}' (known: {', '.join(METHODS)}, each also with {SHIELD_SUFFIX})")


def check_methods(names: Sequence[str]) -> None:
    """A ValueError unless ``names`` holds at least one method and each is known (:func:`check_method`)."""
    if not names:
        raise ValueError("no method given")
    for name in names:
        check_method(name)
