"""Scenario files: the study's defaults in ``scenarios/paper.toml``, a user's TOML laid over them.

``paper.toml`` is the single source of truth for every default parameter (the study's Table 1 weights
included). A user scenario may only name keys that exist there, with a value of the same kind; anything
else fails before any work with the file and the dotted key named. Consumers turn a section into their own
dataclass with :func:`build`, whose ``__post_init__`` checks the values that are impossible rather than
mistyped (a negative rate, a threshold out of order) and raises :class:`ScenarioError` naming the key.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

BUNDLED = Path(__file__).with_name("scenarios")
PAPER_SCENARIO = BUNDLED / "paper.toml"

T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario file or section that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the merged key tree and where its non-default values came from."""

    data: Mapping[str, Any]
    source: str = "paper"

    def section(self, name: str, cls: type[T]) -> T:
        """Build dataclass ``cls`` from the top-level section ``name``."""
        if name not in self.data:
            raise ScenarioError(f"{self.source}: no section [{name}]")
        return build(cls, self.data[name], where=f"{self.source}: {name}")

    def with_overrides(self, overrides: Mapping[str, Any], label: str = "override") -> Scenario:
        """A copy with ``overrides`` (a nested mapping, or dotted keys) laid over it, validated the same way."""
        merged = copy.deepcopy(dict(self.data))
        _overlay(merged, _undot(overrides), label, ())
        return Scenario(merged, f"{self.source}+{label}")


def load_scenario(path: str | Path | None = None) -> Scenario:
    """The paper's scenario, or the file at ``path`` laid over it. A bare name (no folder, no ``.toml``)
    names a scenario bundled in ``twin/scenarios/`` (``"cell_2x2"``). A file with a top-level ``extends``
    (another scenario's bundled name or a .toml path relative to it) is laid over that scenario."""
    base = _read_toml(PAPER_SCENARIO)
    if path is None:
        return Scenario(base, "paper")
    if isinstance(path, str) and path and Path(path).name == path and not path.endswith(".toml"):
        if not (BUNDLED / f"{path}.toml").is_file():
            known = ", ".join(sorted(p.stem for p in BUNDLED.glob("*.toml")))
            raise ScenarioError(f"{path}: no such bundled scenario (bundled: {known}) and not a .toml file")
        path = BUNDLED / f"{path}.toml"
    for layer, source in _chain(Path(path)):
        _overlay(base, layer, source, ())
    return Scenario(base, str(path))


# A scenario file's top-level key naming the scenario it is laid over (a bundled name, or a .toml path relative
# to the file), so that a variant states only what differs from its parent (e.g. an older cell layout).
EXTENDS = "extends"


def _chain(path: Path) -> list[tuple[dict[str, Any], str]]:
    """The files to lay over the paper's defaults, parent first: ``path`` and the scenarios it ``extends``."""
    layers: list[tuple[dict[str, Any], str]] = []
    seen: list[Path] = []
    while True:
        if path.resolve() in seen:
            cycle = " -> ".join(str(p) for p in (*seen, path.resolve()))
            raise ScenarioError(f"{path}: {EXTENDS}: the scenarios extend each other in a cycle ({cycle})")
        seen.append(path.resolve())
        data = _read_toml(path)
        parent = data.pop(EXTENDS, None)
        layers.append((data, str(path)))
        if parent is None:
            return layers[::-1]
        if not isinstance(parent, str) or not parent:
            raise ScenarioError(f"{path}: {EXTENDS}: must name a scenario (bundled, or a .toml file), got {parent!r}")
        if parent.endswith(".toml"):
            path = path.parent / parent
        elif (BUNDLED / f"{parent}.toml").is_file():
            path = BUNDLED / f"{parent}.toml"
        else:
            known = ", ".join(sorted(p.stem for p in BUNDLED.glob("*.toml")))
            raise ScenarioError(f"{path}: {EXTENDS}: no bundled scenario '{parent}' (bundled: {known})")


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: scenario file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def _undot(mapping: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = _undot(value) if isinstance(value, Mapping) else value
    return out


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


# Keys of earlier releases and their names now ("human" is the one word for the human agent), so that an old
# scenario file is told what to write instead.
RENAMED = {"cell.operator_starts": "cell.human_starts", "cell.operator": "cell.human_body"}


def _overlay(base: dict[str, Any], user: Mapping[str, Any], source: str, prefix: tuple[str, ...]) -> None:
    """Lay ``user`` over ``base`` in place; every key must exist in ``base`` with the same kind of value."""
    for key, value in user.items():
        dotted = ".".join((*prefix, key))
        if key not in base:
            if base.get("_open", False):
                # A table of user-named entries (stations, task types): a new entry is taken as given and
                # checked by the dataclass that consumes it.
                base[key] = copy.deepcopy(value)
                continue
            known = ", ".join(sorted(k for k in base if k != "_open")) or "none"
            hint = f"; renamed to '{RENAMED[dotted]}'" if dotted in RENAMED else ""
            raise ScenarioError(f"{source}: unknown key '{dotted}'{hint} (known here: {known})")
        want, got = _kind(base[key]), _kind(value)
        # A word default may stand for a number ("auto", "red"): the section's dataclass decides what it takes.
        if want != got and not (want == "string" and got == "number"):
            raise ScenarioError(f"{source}: key '{dotted}' must be a {want}, got {got} {value!r}")
        if want == "table":
            _overlay(base[key], value, source, (*prefix, key))
        else:
            base[key] = copy.deepcopy(value)


def build(cls: type[T], mapping: Mapping[str, Any], where: str) -> T:
    """Instantiate dataclass ``cls`` from ``mapping``, checking names and types field by field."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    if not isinstance(mapping, Mapping):
        raise ScenarioError(f"{where}: must be a table, got {mapping!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(mapping) - set(fields) - {"_open"})
    if unknown:
        raise ScenarioError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(fields))})")
    kwargs: dict[str, Any] = {}
    for name, field in fields.items():
        key = f"{where}.{name}"
        if name not in mapping:
            if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                raise ScenarioError(f"{key}: missing")
            continue
        kwargs[name] = _coerce(hints[name], mapping[name], key)
    try:
        return cls(**kwargs)
    except ValueError as exc:
        # From __post_init__ checks (require() here, or a ValueError in a module that must not import the
        # twin); by convention the message starts with the field's name.
        raise ScenarioError(f"{where}.{exc}") from None
    except TypeError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _coerce(hint: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for option in args:
            if option is type(None) and value is None:
                return None
            try:
                return _coerce(option, value, key)
            except ScenarioError as exc:
                errors.append(str(exc))
        raise ScenarioError(errors[-1] if errors else f"{key}: bad value {value!r}")
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return build(hint, value, key)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{key}: must be an array, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ScenarioError(f"{key}: must have {len(args)} entries, got {len(value)}")
            return tuple(_coerce(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
        item = args[0] if args else Any
        items = [_coerce(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{key}: must be a table, got {value!r}")
        return {k: _coerce(args[1] if args else Any, v, f"{key}.{k}") for k, v in value.items() if k != "_open"}
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{key}: must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{key}: must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key}: must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{key}: must be a string, got {value!r}")
        return value
    if origin is typing.Literal:
        if value not in args:
            raise ScenarioError(f"{key}: must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    raise TypeError(f"{key}: unsupported field type {hint!r}")


def require(condition: bool, field: str, message: str) -> None:
    """For ``__post_init__`` checks: raise a :class:`ScenarioError` naming ``field`` unless ``condition``.

    :func:`build` prefixes the file and section, so the user reads e.g. ``paper: auction.w1: must be >= 0``.
    """
    if not condition:
        raise ScenarioError(f"{field}: {message}")
