"""Third-party allocators: a function ``WDPInstance -> Allocation`` named ``module:function``, or registered by an
installed package under the entry-point group ``fatigue_auction.allocators``.

:func:`plug` imports one and checks it on small instances before it is used (found, callable with one
instance, no exception, a feasible allocation of that instance's own bids whose welfare is its bids' sum, the
same answer twice), so that a campaign refuses what it cannot use before any episode, naming the function.
:meth:`Plugged.allocate` checks every later answer the same way, naming where it was given (a campaign's
round), since a function that passed the check may still be wrong on another instance.

A plugged method's name in results (its *label*) must name files: ``module:function`` becomes
``module.function``; an entry point's name is its label.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import math
import os
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from fatigue_auction.allocators.greedy import Allocation
from fatigue_auction.allocators.instance import WDPInstance

GROUP = "fatigue_auction.allocators"
_LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")  # the results layout's method names, without '+'
_WELFARE_TOL = 1e-9  # relative: a welfare the function reports against the sum of its winners' values


class PluggedAllocatorError(ValueError):
    """A plugged allocator that cannot be used; the message names the function (and where it failed)."""


@dataclass(frozen=True)
class Plugged:
    """A plugged allocator, imported and checked. ``label``: its method name in results; ``target``:
    ``module:function``; ``distribution``/``version``: the installed package that provides it ("" when none
    does, e.g. a module in the working directory); ``source_sha256``: the module file's hash; ``import_root``:
    the folder its top-level module was imported from (for worker processes, see :func:`load_target`)."""

    label: str
    target: str
    function: Callable[[WDPInstance], Any]
    distribution: str
    version: str
    source_sha256: str
    import_root: str

    @property
    def title(self) -> str:
        """How messages name it: the label, and its import path where that says more."""
        return self.target if self.label == self.target.replace(":", ".") else f"{self.label} ({self.target})"

    def allocate(self, inst: WDPInstance, where: str = "") -> Allocation:
        """The function's allocation of ``inst``, checked (:func:`checked`); a
        :class:`PluggedAllocatorError` naming the function and ``where`` for anything wrong."""
        at = f" on {where}" if where else ""
        try:
            answer = self.function(inst)
        except Exception as exc:
            raise PluggedAllocatorError(f"allocator {self.title} raised{at}: {type(exc).__name__}: {exc}") from exc
        try:
            return checked(inst, answer)
        except PluggedAllocatorError as exc:
            raise PluggedAllocatorError(f"allocator {self.title}{at}: {exc}") from None

    def record(self) -> dict[str, str]:
        """What a campaign's manifest keeps of it."""
        return {
            "target": self.target,
            "distribution": self.distribution,
            "version": self.version,
            "source_sha256": self.source_sha256,
        }


def is_plugged(name: str) -> bool:
    """Whether ``name`` is written as an import path (``module:function``) rather than a method's name."""
    return ":" in name


def label_of(target: str) -> str:
    """The method name of ``module:function`` in results: ``module.function``."""
    return target.replace(":", ".")


def entry_points() -> dict[str, metadata.EntryPoint]:
    """The allocators installed packages register, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=GROUP)}


def checked(inst: WDPInstance, answer: Any) -> Allocation:
    """``answer`` as an :class:`Allocation` of ``inst`` (winners ascending, as int64), or a
    :class:`PluggedAllocatorError` saying why it is none: not an allocation, indices that are not bids of
    ``inst``, an infeasible set of bids, or a welfare that is not the sum of the winners' values."""
    winners, welfare = getattr(answer, "winners", None), getattr(answer, "welfare", None)
    if winners is None or welfare is None:
        raise PluggedAllocatorError(f"returned {type(answer).__name__}, not an Allocation (winners, welfare)")
    w = np.asarray(winners)
    if w.ndim != 1 or not (w.size == 0 or np.issubdtype(w.dtype, np.integer)):
        raise PluggedAllocatorError(f"winners must be a one-dimensional array of bid indices, got {w!r}")
    w = np.sort(w.astype(np.int64))
    if w.size and (w[0] < 0 or w[-1] >= inst.n_bids):
        raise PluggedAllocatorError(
            f"foreign allocation: bid index {int(w[0] if w[0] < 0 else w[-1])} is not a bid of this instance "
            f"(bids 0..{inst.n_bids - 1})"
        )
    problems = inst.violations(w)
    if problems:
        raise PluggedAllocatorError(f"infeasible allocation (winners {w.tolist()}): {'; '.join(problems)}")
    value = inst.welfare(w)
    try:
        reported = float(welfare)
    except (TypeError, ValueError):
        raise PluggedAllocatorError(f"welfare {welfare!r} is not a number") from None
    if not math.isclose(reported, value, rel_tol=_WELFARE_TOL, abs_tol=_WELFARE_TOL):
        raise PluggedAllocatorError(f"reports welfare {reported!r}, but its winners' bids sum to {value!r}")
    return Allocation(w, value)


def check_instances() -> list[tuple[str, WDPInstance]]:
    """The small instances a plugged allocator must allocate feasibly before it is used: one bid; and one
    round as the co-simulation makes them (agent 0 a human, 1 and 2 robots), in which capacities, an XOR
    group, overlapping bundles and a joint bid of the human and a robot all bind."""
    one = WDPInstance.from_bids(1, [(0, [0], 1.0, 1.0)], capacities=[2.0])
    cell = WDPInstance.from_bids(
        4,
        [
            (0, [0], 3.0, 6.0),  # the human's two best bids do not both fit its 10 s
            (0, [1], 3.0, 6.0),
            (1, [0, 1], 2.5, 8.0),  # a robot bundle overlapping both
            (1, [2], 2.0, 3.0, 0),  # an XOR pair of the same robot
            (1, [3], 2.0, 3.0, 0),
            (2, [2], 1.5, 4.0),  # robot 2's own bid and the joint bid do not both fit its 5 s
            (0, [3], 1.0, 2.0, -1, (2,)),  # a joint bid: uses the human's and robot 2's capacity
        ],
        capacities=[10.0, 10.0, 5.0],
    )
    return [("the one-bid check instance", one), ("the check instance of a round", cell)]


@functools.cache
def plug(name: str) -> Plugged:
    """The allocator ``name`` (``module:function``, imported from the installed packages or the working
    directory; or an entry point's name), imported and checked on
    :func:`check_instances` (once per process). :class:`PluggedAllocatorError` names the function for
    anything that makes it unusable; a name that is neither form raises it too."""
    if is_plugged(name):
        # As `python -m` would: a module in the working directory imports (after the installed packages).
        add_import_root(os.getcwd())
        label, target, dist, version = label_of(name), name, "", ""
    else:
        ep = entry_points().get(name)
        if ep is None:
            raise PluggedAllocatorError(f"no allocator named '{name}' is installed (entry-point group {GROUP})")
        label, target = name, ep.value
        dist, version = (ep.dist.name, ep.dist.version) if ep.dist is not None else ("", "")
    if not _LABEL.match(label):
        raise PluggedAllocatorError(
            f"allocator '{name}': its method name '{label}' must use letters, digits, '_', '.' and '-' only"
        )
    function, module = load_target(target)
    if not dist:
        dist, version = _distribution_of(module.__name__)
    plugged = Plugged(label, target, function, dist, version, _source_hash(module), _import_root(module))
    _check(plugged)
    return plugged


@functools.cache
def plug_target(label: str, target: str) -> Plugged:
    """The allocator a campaign's episode names by ``label`` (its driver plugged ``target``), imported in this
    process and checked again (:func:`plug`): a worker may import another module than the driver did."""
    function, module = load_target(target)
    plugged = Plugged(label, target, function, "", "", _source_hash(module), _import_root(module))
    _check(plugged)
    return plugged


def add_import_root(import_root: str) -> None:
    """Put ``import_root`` (the folder a campaign's driver imported a plugged module from) at the end of
    ``sys.path`` when it is missing there: a worker process started before the driver imported a module of
    the working directory does not have it (installed packages still come first)."""
    if import_root and import_root not in sys.path:
        sys.path.append(import_root)


def load_target(target: str) -> tuple[Callable[[WDPInstance], Any], Any]:
    """The function ``module:function`` names (an attribute path after the colon), and its module."""
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise PluggedAllocatorError(f"allocator '{target}': write it as module:function (e.g. mypkg.alloc:greedy)")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PluggedAllocatorError(f"allocator '{target}': cannot import module '{module_name}': {exc}") from None
    except Exception as exc:
        raise PluggedAllocatorError(
            f"allocator '{target}': importing '{module_name}' raised {type(exc).__name__}: {exc}"
        ) from None
    found: Any = module
    for part in attr.split("."):
        if not hasattr(found, part):
            raise PluggedAllocatorError(f"allocator '{target}': module '{module_name}' has no '{attr}'")
        found = getattr(found, part)
    if not callable(found):
        raise PluggedAllocatorError(f"allocator '{target}': '{attr}' is a {type(found).__name__}, not a function")
    try:
        signature = inspect.signature(found)
    except (TypeError, ValueError):  # a builtin without a signature: its first call is the check
        signature = None
    if signature is not None:
        try:
            signature.bind(object())
        except TypeError:
            raise PluggedAllocatorError(
                f"allocator '{target}': wrong signature {attr}{signature}: it must take one argument, the "
                f"WDPInstance, and return an Allocation"
            ) from None
    return found, module


def _check(plugged: Plugged) -> None:
    for where, inst in check_instances():
        first = plugged.allocate(inst, where)
        again = plugged.allocate(inst, where)
        if not np.array_equal(first.winners, again.winners):
            raise PluggedAllocatorError(
                f"allocator {plugged.title} gives different allocations of {where} ({first.winners.tolist()}, "
                f"then {again.winners.tolist()}): episodes would not be reproducible"
            )


def _distribution_of(module: str) -> tuple[str, str]:
    """The installed distribution (name, version) that provides top-level module ``module``'s package; ("",
    "") when none does."""
    names = metadata.packages_distributions().get(module.partition(".")[0], [])
    if not names:
        return "", ""
    try:
        return names[0], metadata.version(names[0])
    except metadata.PackageNotFoundError:
        return names[0], ""


def _source_hash(module: Any) -> str:
    path = getattr(module, "__file__", None)
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else ""
    except OSError:
        return ""


def _import_root(module: Any) -> str:
    """The ``sys.path`` folder the module's top-level package was found in ("" for a module without a file)."""
    path = getattr(module, "__file__", None)
    if not path:
        return ""
    depth = module.__name__.count(".") + (Path(path).stem == "__init__")
    return str(Path(path).resolve().parents[depth])


def allocators_named(
    names: list[str], builtin: Mapping[str, Callable[[WDPInstance], Allocation]]
) -> dict[str, Callable[[WDPInstance], Allocation]]:
    """Per name, the allocator to run on an instance, by its label: a ``builtin`` one, or a plugged one
    (:func:`plug`, each answer checked). A :class:`PluggedAllocatorError` for a name that is neither."""
    chosen: dict[str, Callable[[WDPInstance], Allocation]] = {}
    for name in names:
        if name in builtin:
            chosen[name] = builtin[name]
        elif is_plugged(name) or name in entry_points():
            p = plug(name)
            chosen[p.label] = p.allocate
        else:
            raise PluggedAllocatorError(
                f"unknown allocator '{name}'; choose from {', '.join(builtin)}, or plug one: module:function, or "
                f"the name of an entry point in the group {GROUP}"
            )
    return chosen
