"""What every fatigue unit offers and how it fails, shared by the in-process and the isolated unit.

:class:`FatigueModel` is the protocol the twin's human model steps and asks (``fmus.unit.FatigueUnit`` and
``fmus.isolated.IsolatedFatigueUnit`` provide it); :class:`FatigueFMUError` is the error both raise: an FMU
error status, a NaN or a fatigue outside [0, 1] stops the caller with the FMU's path, the variable, the
simulation time and the value in the message.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

__all__ = ["FatigueFMUError", "FatigueModel"]


class FatigueModel(Protocol):
    """One fatigue FMU instance as its user sees it. A unit that also has ``FatigueUnit``'s batch look-ahead
    ``predict_tasks`` is asked through it."""

    fatigue: float
    time: float  # the simulated seconds it has been stepped to

    def set_load(self, tl: float, rest: bool | None = None) -> None: ...
    def step(self, h: float) -> float: ...
    def predict_each(self, segments: Sequence[tuple[float, float]]) -> list[float]: ...
    def outputs(self) -> dict[str, float]: ...
    def close(self) -> None: ...


class FatigueFMUError(RuntimeError):
    """A fatigue FMU failed or produced an impossible value; names the FMU, variable, time and value. ``code``
    is the finding's kind where the raiser knows it (``fmus.findings``: ``parameter``, ...)."""

    def __init__(
        self,
        path: str | Path,
        what: str,
        *,
        variable: str | None = None,
        time: float | None = None,
        value: Any = None,
        fmu_log: Sequence[str] = (),
        code: str | None = None,
    ):
        self.path, self.variable, self.time, self.value, self.code = str(path), variable, time, value, code
        where = []
        if variable is not None:
            where.append(f"variable {variable!r}")
        if time is not None:
            where.append(f"t = {time:.6g} s")
        if value is not None:
            where.append(f"value = {value!r}")
        text = f"{self.path}: {what}" + (f" ({', '.join(where)})" if where else "")
        if fmu_log:
            text += "; FMU log: " + " | ".join(fmu_log)
        super().__init__(text)

    def __reduce__(self):  # picklable, so that an isolated FMU process can send it back unchanged
        return (_rebuild_error, (type(self), str(self), self.path, self.variable, self.time, self.value, self.code))


def _rebuild_error(
    cls: type[FatigueFMUError], message: str, path: str, variable: Any, time: Any, value: Any, code: str | None = None
) -> FatigueFMUError:
    err = cls.__new__(cls)
    RuntimeError.__init__(err, message)
    err.path, err.variable, err.time, err.value, err.code = path, variable, time, value, code
    return err
