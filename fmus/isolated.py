"""``--isolate-fmu``: the fatigue FMU runs in a child process, so a crashing native library ends one episode.

:class:`IsolatedFatigueUnit` has the interface of :class:`fmus.unit.FatigueUnit`. The child owns a
``FatigueUnit``; the parent talks to it over a pipe: one small fixed-format message per step (load, rest,
h -> fatigue), pickled tuples for everything else. If the child dies (a segfault in the FMU, say), the next
call raises :class:`FatigueFMUCrash` naming the FMU, the signal and the simulation time; the parent and
the campaign live on.
"""

from __future__ import annotations

import math
import multiprocessing
import pickle
import signal
import struct
from collections.abc import Mapping, Sequence
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from fatigue_auction.fmus.checks import VariableMap
from fatigue_auction.fmus.interface import FatigueFMUError
from fatigue_auction.fmus.local import open_in_process

_STEP = struct.Struct("<cddB")  # b"S", h, load, rest
_STEPPED = struct.Struct("<cd")  # b"K", fatigue


class FatigueFMUCrash(FatigueFMUError):
    """The process that ran the FMU died; the message names the FMU, how it died and when."""


class IsolatedSnapshot:
    """A snapshot kept in the child process, referred to by number."""

    def __init__(self, key: int, time: float, fatigue: float, load: float, rest: bool):
        self.key, self.time, self.fatigue, self.load, self.rest = key, time, fatigue, load, rest


class IsolatedFatigueUnit:
    """A fatigue unit in a child process (the constructor of ``fmus.local.open_in_process``, the methods of
    :class:`~fatigue_auction.fmus.unit.FatigueUnit`)."""

    def __init__(
        self,
        path: str | Path,
        variable_map: VariableMap | Mapping[str, str] | str | None = None,
        parameters: Mapping[str, Any] | None = None,
        name: str = "fatigue",
        **options: Any,
    ):
        self.path = Path(path)
        self.name = name
        self.time = float(options.get("start_time", 0.0))
        self.fatigue = math.nan
        self._load, self._rest = 0.0, False
        ctx = multiprocessing.get_context("spawn")  # no fork: the parent may hold threads (dask, pybullet)
        self._conn, child = ctx.Pipe(duplex=True)
        vmap = VariableMap.coerce(variable_map)
        proc = ctx.Process(
            target=_serve,
            args=(child, str(path), vmap, dict(parameters or {}), name, options),
            name=f"fatigue-fmu-{name}",
            daemon=True,
        )
        self._proc: BaseProcess | None = proc  # None once closed
        proc.start()
        child.close()
        try:
            (
                self.fmi,
                self.can_save_state,
                self.variable_map,
                self.fatigue,
                self.advisories,
                self.interface,
                self.solver,
            ) = self._call(None)
        except BaseException:
            self.close()
            raise

    # --- protocol --------------------------------------------------------------------------------------

    def _call(self, message: tuple | None) -> Any:
        try:
            if message is not None:
                self._conn.send(message)
            reply = self._conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            raise self._crash(message[0] if message else "loading") from None
        return self._unwrap(reply)

    def _unwrap(self, reply: tuple) -> Any:
        if reply[0] == "ok":
            return reply[1]
        raise reply[1]

    def _crash(self, doing: str) -> FatigueFMUCrash:
        proc = self._proc
        if proc is None:
            return FatigueFMUCrash(self.path, f"the isolated FMU was closed before {doing}", time=self.time)
        proc.join(timeout=5.0)
        code = proc.exitcode
        if code is None:
            how = "stopped answering"
        elif code < 0:
            try:
                how = f"was killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"was killed by signal {-code}"
        else:
            how = f"exited with status {code}"
        return FatigueFMUCrash(
            self.path, f"the isolated FMU process {how} while {doing}", time=self.time, value=self._load
        )

    # --- the FatigueUnit interface ---------------------------------------------------------------------

    def set_load(self, tl: float, rest: bool | None = None) -> None:
        if not (0.0 <= tl <= 1.0):
            raise FatigueFMUError(
                self.path, "load outside [0, 1]", variable=self.variable_map.load, time=self.time, value=tl
            )
        self._load, self._rest = float(tl), bool(rest)

    def step(self, h: float) -> float:
        try:
            self._conn.send_bytes(_STEP.pack(b"S", h, self._load, self._rest))
            reply = self._conn.recv_bytes()
        except (EOFError, OSError, BrokenPipeError):
            raise self._crash("stepping") from None
        if reply[:1] == b"K":
            self.fatigue = _STEPPED.unpack(reply)[1]
            self.time += h
            return self.fatigue
        return self._unwrap(pickle.loads(reply))

    def outputs(self) -> dict[str, float]:
        return self._call(("outputs",))

    def snapshot(self) -> IsolatedSnapshot:
        key = self._call(("snapshot", self._load, self._rest))
        return IsolatedSnapshot(key, self.time, self.fatigue, self._load, self._rest)

    def restore(self, snapshot: IsolatedSnapshot) -> None:
        self._call(("restore", snapshot.key))
        self.time, self.fatigue, self._load, self._rest = snapshot.time, snapshot.fatigue, snapshot.load, snapshot.rest

    def release(self, snapshot: IsolatedSnapshot) -> None:
        self._call(("release", snapshot.key))

    def predict(self, segments: Sequence[tuple[float, float]]) -> float:
        return self.predict_each(segments)[-1] if segments else self.fatigue

    def predict_each(self, segments: Sequence[tuple[float, float]]) -> list[float]:
        return self._call(("predict", self._load, self._rest, [tuple(map(float, s)) for s in segments]))

    def close(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is None:
            return
        self._proc = None
        if proc.is_alive():
            try:
                self._conn.send(("close",))
                self._conn.recv()
            except (EOFError, OSError, BrokenPipeError):
                pass
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
        self._conn.close()

    def __enter__(self) -> IsolatedFatigueUnit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve(conn: Any, path: str, vmap: Any, parameters: dict, name: str, options: dict) -> None:
    """Child process: own one fatigue unit and answer the parent until told to close."""
    try:
        unit = open_in_process(path, vmap, parameters, name, **options)
    except Exception as exc:  # sent back to be raised in the parent, whatever it is
        conn.send(("error", _portable(exc)))
        return
    conn.send(
        (
            "ok",
            (
                unit.fmi,
                unit.can_save_state,
                unit.variable_map,
                unit.fatigue,
                unit.advisories,
                unit.interface,
                getattr(unit, "solver", None),
            ),
        )
    )
    snapshots: dict[int, Any] = {}
    try:
        while True:
            message = conn.recv_bytes()
            if message[:1] == b"S":
                _, h, load, rest = _STEP.unpack(message)
                try:
                    unit.set_load(load, bool(rest))
                    conn.send_bytes(_STEPPED.pack(b"K", unit.step(h)))
                except Exception as exc:
                    conn.send_bytes(pickle.dumps(("error", _portable(exc))))
                continue
            op, *args = pickle.loads(message)
            try:
                if op == "close":
                    conn.send(("ok", None))
                    return
                if op == "outputs":
                    result: Any = unit.outputs()
                elif op == "snapshot":
                    unit.set_load(args[0], args[1])
                    snap = unit.snapshot()
                    result = id(snap)
                    snapshots[result] = snap
                elif op == "restore":
                    unit.restore(snapshots[args[0]])
                    result = None
                elif op == "release":
                    unit.release(snapshots.pop(args[0]))
                    result = None
                elif op == "predict":
                    unit.set_load(args[0], args[1])
                    result = unit.predict_each(args[2])
                else:
                    raise ValueError(f"unknown request {op!r}")
                conn.send(("ok", result))
            except Exception as exc:
                conn.send(("error", _portable(exc)))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        unit.close()


def _portable(exc: BaseException) -> BaseException:
    """The exception itself if it pickles, else a RuntimeError carrying its text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
