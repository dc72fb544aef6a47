"""CATS files (Leyton-Brown, Pearson & Shoham, EC 2000) in and out (the distributions are in
``allocators.distributions``).

File format: ``%`` comment lines; header lines ``goods N``, ``bids M``, ``dummy D``; then one bid per line,
``id price good ... #``. Goods ``>= N`` are dummy goods: bids sharing one form an XOR group. CATS has no
agents or capacities; this project stores them in ``%!`` lines (comments to any other CATS reader):
``%! agents A``, ``%! capacity a C`` and ``%! bid id agent duration [partner ...]`` (the partners: the other
agents of a coalition bid), so a logged auction round survives a round trip. Files without partners read as
before.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fatigue_auction.allocators.instance import Bid, InstanceError, WDPInstance


class CatsFormatError(ValueError):
    """A malformed CATS file; the message starts with ``file:line:``."""


# ------------------------------------------------------------------------------------------------ reading
def read_cats(path: str | Path) -> WDPInstance:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CatsFormatError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_cats(text, str(path))


def parse_cats(text: str, name: str = "<string>") -> WDPInstance:
    header: dict[str, int] = {}
    bids: list[tuple[int, float, list[int], int]] = []  # (line, price, goods, dummy or -1)
    ext: dict = {"agents": 1, "capacity": {}, "bid": {}}

    def fail(line: int, msg: str) -> CatsFormatError:
        return CatsFormatError(f"{name}:{line}: {msg}")

    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("%!"):
            _parse_extension(line[2:].split(), lineno, fail, ext)
            continue
        if not line or line.startswith("%"):
            continue
        words = line.split()
        if words[0] in ("goods", "bids", "dummy"):
            if len(words) != 2 or not words[1].isdigit():
                raise fail(lineno, f"expected '{words[0]} <non-negative integer>', got {line!r}")
            if bids:
                raise fail(lineno, f"header line '{words[0]}' after the first bid")
            header[words[0]] = int(words[1])
            continue
        for key in ("goods", "bids"):
            if key not in header:
                raise fail(lineno, f"bid line before the '{key} N' header")
        if words[-1] != "#":
            raise fail(lineno, "bid line does not end with '#'")
        if len(words) < 3:
            raise fail(lineno, "bid line needs 'id price good ... #'")
        try:
            price = float(words[1])
        except ValueError:
            raise fail(lineno, f"price {words[1]!r} is not a number") from None
        if not (math.isfinite(price) and price > 0):
            raise fail(lineno, f"price must be finite and > 0, got {words[1]}")
        n, d = header["goods"], header.get("dummy", 0)
        goods, dummy = [], -1
        for w in words[2:-1]:
            if not w.isdigit():
                raise fail(lineno, f"good {w!r} is not a non-negative integer")
            g = int(w)
            if g >= n + d:
                raise fail(lineno, f"good {g} out of range 0..{n + d - 1} (goods {n}, dummy {d})")
            if g < n:
                if g in goods:
                    raise fail(lineno, f"good {g} repeated in the bid")
                goods.append(g)
            elif dummy >= 0 and dummy != g:
                raise fail(lineno, f"bid names two dummy goods ({dummy} and {g}); one XOR group per bid")
            else:
                dummy = g
        if not goods:
            raise fail(lineno, "bid has no real good (only dummy goods)")
        bids.append((lineno, price, goods, dummy))

    for key in ("goods", "bids"):
        if key not in header:
            raise CatsFormatError(f"{name}: missing header line '{key} N'")
    if len(bids) != header["bids"]:
        raise CatsFormatError(f"{name}: header says bids {header['bids']} but the file has {len(bids)}")
    caps = [ext["capacity"].get(a, math.inf) for a in range(ext["agents"])]
    out = []
    for j, (_lineno, price, goods, dummy) in enumerate(bids):
        agent, duration, partners = ext["bid"].get(j, (0, 0.0, ()))
        out.append(Bid(agent, goods, price, duration, dummy - header["goods"] if dummy >= 0 else -1, partners))
    try:
        return WDPInstance.from_bids(header["goods"], out, capacities=caps)
    except InstanceError as exc:
        raise CatsFormatError(f"{name}: {exc}") from None


def _parse_extension(words, lineno, fail, ext: dict) -> None:
    """``%! agents A`` | ``%! capacity AGENT C`` | ``%! bid ID AGENT DURATION [PARTNER ...]`` into ``ext``."""
    try:
        if words[0] == "agents" and len(words) == 2 and int(words[1]) >= 1:
            ext["agents"] = int(words[1])
        elif words[0] == "capacity" and len(words) == 3:
            ext["capacity"][int(words[1])] = float(words[2])
        elif words[0] == "bid" and len(words) >= 4:
            ext["bid"][int(words[1])] = (int(words[2]), float(words[3]), tuple(int(w) for w in words[4:]))
        else:
            raise ValueError
    except (ValueError, IndexError):
        raise fail(lineno, f"bad extension line '%! {' '.join(words)}'") from None


# ------------------------------------------------------------------------------------------------ writing
def format_cats(inst: WDPInstance, comment: str = "") -> str:
    lines = [f"% {c}" for c in comment.splitlines()]
    lines += [f"goods {inst.n_tasks}", f"bids {inst.n_bids}", f"dummy {inst.n_groups}", ""]
    plain = inst.n_agents == 1 and not np.isfinite(inst.capacities).any() and not inst.durations.any()
    if not plain:
        lines.append(f"%! agents {inst.n_agents}")
        lines += [f"%! capacity {a} {c!r}" for a, c in enumerate(inst.capacities.tolist()) if math.isfinite(c)]
        # A coalition bid's line ends with its partners (its agents after the lead agent).
        partners = [""] * inst.n_bids
        if inst.has_coalitions:
            for j in np.flatnonzero(np.diff(inst.bid_agent_ptr) > 1).tolist():
                partners[j] = "".join(f" {p}" for p in inst.agents_of(j)[1:].tolist())
        pairs = zip(inst.bid_agent.tolist(), inst.durations.tolist(), partners, strict=True)
        lines += [f"%! bid {j} {a} {d!r}{p}" for j, (a, d, p) in enumerate(pairs)]
        lines.append("")
    for j in range(inst.n_bids):
        goods = inst.bundle(j).tolist()
        if inst.xor_group[j] >= 0:
            goods.append(inst.n_tasks + int(inst.xor_group[j]))
        # repr keeps every bit of the float, so a round trip is exact.
        lines.append(f"{j}\t{float(inst.values[j])!r}\t" + "\t".join(map(str, goods)) + "\t#")
    return "\n".join(lines) + "\n"


def write_cats(inst: WDPInstance, path: str | Path, comment: str = "") -> None:
    Path(path).write_text(format_cats(inst, comment))
