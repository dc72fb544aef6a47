"""Parameters for a fatigue FMU (``--fmu-param``, ``[fatigue.parameters]``), checked against its model
description before any native code runs: an unknown name, a value of the wrong type, out of the declared range,
or a variable that cannot be set before initialisation fails with the variable named.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from fmpy.model_description import ModelDescription

__all__ = ["SETTABLE", "ParameterError", "checked_parameters", "parse_parameter"]

# Causalities whose start value an importer may set before initialisation (FMI 2.0 §2.2.7, FMI 3.0 §2.4.7).
SETTABLE = ("parameter", "structuralParameter", "input")
Kind = Literal["float", "int", "bool"]
_FLOAT = ("Real", "Float64", "Float32")
_INT = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")


class ParameterError(ValueError):
    """Parameters that cannot be set; names the first bad variable (``variable``) and lists every problem."""

    def __init__(self, problems: list[str], variable: str, value: Any):
        self.problems, self.variable, self.value = problems, variable, value
        super().__init__("; ".join(problems))


@dataclass(frozen=True)
class Setting:
    """A parameter value ready for the FMU: its value reference, the setter family and the converted value."""

    name: str
    value_reference: int
    kind: Kind
    type: str
    value: float | int | bool


def checked_parameters(md: ModelDescription, parameters: Mapping[str, Any]) -> list[Setting]:
    """The ``parameters`` (name -> value; an enumeration takes its item name or value) as settings for the FMU of
    ``md``; raises :class:`ParameterError` listing every problem."""
    variables = {v.name: v for v in md.modelVariables}
    settable = sorted(n for n, v in variables.items() if v.causality in ("parameter", "structuralParameter"))
    out: list[Setting] = []
    problems: list[str] = []
    first: tuple[str, Any] | None = None  # the first bad parameter and its value
    for name, value in parameters.items():
        var = variables.get(name)
        try:
            if var is None:
                raise ValueError(f"no settable parameter(s) {name!r} (parameters: {', '.join(settable) or 'none'})")
            out.append(_setting(var, value))
        except ValueError as exc:
            problems.append(str(exc))
            first = first or (name, value)
    if first is not None:  # some problem was found
        raise ParameterError(problems, *first)
    return out


def parse_parameter(text: str, option: str = "--fmu-param") -> tuple[str, Any]:
    """``NAME=VALUE`` with VALUE an integer, a number, true/false or else text (an enumeration item)."""
    name, sep, value = (s.strip() for s in text.partition("="))
    if not sep or not name or not value:
        raise ValueError(f"{option} {text!r}: expected NAME=VALUE")
    for convert in (int, float):
        try:
            return name, convert(value)
        except ValueError:
            pass
    if value.lower() in ("true", "false"):
        return name, value.lower() == "true"
    return name, value


def _setting(var: Any, value: Any) -> Setting:
    name, t = var.name, var.type
    if var.causality not in SETTABLE:
        raise ValueError(
            f"variable {name!r} has causality {var.causality!r}: only a parameter or an input can be "
            "set (before initialisation)"
        )
    if var.variability == "constant":
        raise ValueError(f"variable {name!r} is a constant and cannot be set")
    if t in _FLOAT:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"parameter {name!r} is of type {t}: needs a finite number, got {value!r}")
        converted: float | int | bool = float(value)
        kind: Kind = "float"
    elif t == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"parameter {name!r} is Boolean: needs true or false, got {value!r}")
        converted, kind = value, "bool"
    elif t == "Enumeration":
        items = {item.name: int(item.value) for item in var.declaredType.items}
        if isinstance(value, str) and value in items:
            converted = items[value]
        elif not isinstance(value, bool) and isinstance(value, int) and value in items.values():
            converted = value
        else:
            raise ValueError(
                f"parameter {name!r} is an enumeration: {value!r} is none of its items (items: {', '.join(items)})"
            )
        kind = "int"
    elif t in _INT:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"parameter {name!r} is of type {t}: needs an integer, got {value!r}")
        converted, kind = value, "int"
    else:
        raise ValueError(f"parameter {name!r} is of type {t}, which a fatigue unit does not set")
    low, high = (float(x) if x is not None else None for x in (var.min, var.max))
    if kind != "bool" and ((low is not None and converted < low) or (high is not None and converted > high)):
        raise ValueError(
            f"parameter {name!r} = {value!r} is outside its declared range "
            f"[{var.min if low is not None else '-inf'}, {var.max if high is not None else 'inf'}]"
        )
    return Setting(name, var.valueReference, kind, t, converted)
