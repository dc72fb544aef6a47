"""Open a fatigue unit in this process or in a child process: the one place that makes that choice.

The layers below it, each usable alone: ``fmus.checks`` (refuse or warn about an FMU before any native code
runs, the classes of its findings in ``fmus.findings``), ``fmus.parameters`` (parameters checked against the
model description), ``fmus.unit`` (step one Co-Simulation FMU through fmpy), ``fmus.exchange`` (integrate a
Model Exchange FMU behind the same interface), ``fmus.local`` (the choice between those two),
``fmus.isolated`` (either in a child process), and ``fmus.interface`` (the protocol all provide and the error
all raise).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fatigue_auction.fmus.checks import VariableMap
from fatigue_auction.fmus.isolated import IsolatedFatigueUnit
from fatigue_auction.fmus.local import open_in_process
from fatigue_auction.fmus.unit import FatigueUnit


def open_fatigue_unit(
    path: str | Path,
    variable_map: VariableMap | Mapping[str, str] | str | None = None,
    parameters: Mapping[str, Any] | None = None,
    name: str = "fatigue",
    *,
    isolate: bool = False,
    **options: Any,
) -> FatigueUnit | IsolatedFatigueUnit:
    """A :class:`FatigueUnit` (or its Model Exchange kind), or with ``isolate`` (``--isolate-fmu``) the same
    interface in a child process. ``options``: ``interface`` ("cs" or "me", ``--fmi-interface``), ``strict``
    (refuse advisory findings too, ``--strict``), ``start_time``, ``max_bytes`` and the Model Exchange solver's."""
    if isolate:
        return IsolatedFatigueUnit(path, variable_map, parameters, name, **options)
    return open_in_process(path, variable_map, parameters, name, **options)
