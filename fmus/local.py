"""Open a fatigue unit in this process over the interface the checks chose: Co-Simulation or Model Exchange.

``fmus.runtime.open_fatigue_unit`` calls it for an in-process unit, and the child process of
``fmus.isolated`` for its own; the checks (``fmus.checks``) run first and decide the interface: the one asked
for, else Co-Simulation where the FMU has it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fatigue_auction.fmus.checks import DEFAULT_MAX_BYTES, Interface, VariableMap, checked_fmu
from fatigue_auction.fmus.exchange import ExchangeUnit
from fatigue_auction.fmus.unit import FatigueUnit


def open_in_process(
    path: str | Path,
    variable_map: VariableMap | Mapping[str, str] | str | None = None,
    parameters: Mapping[str, Any] | None = None,
    name: str = "fatigue",
    *,
    interface: Interface | None = None,
    strict: bool = False,
    max_bytes: int = DEFAULT_MAX_BYTES,
    **options: Any,
) -> FatigueUnit:
    """A :class:`FatigueUnit` (Co-Simulation) or an :class:`ExchangeUnit` (Model Exchange) for the FMU at
    ``path``; ``options`` go to the unit (``start_time``; for Model Exchange ``solver``, ``tolerance``,
    ``max_step``)."""
    checked = checked_fmu(path, variable_map, max_bytes, interface=interface, strict=strict)
    cls = ExchangeUnit if checked.interface == "me" else FatigueUnit
    return cls(path, variable_map, parameters, name, strict=strict, max_bytes=max_bytes, **options)
