"""The compiler switch for the project's inner loops: numba's ``njit``, or plain Python without numba.

With numba installed (and ``FATIGUE_AUCTION_NO_NUMBA`` not ``1``) :func:`njit` is numba's; otherwise it returns
the function unchanged, with ``.py_func`` pointing at itself as numba's does, so that code written against
``.py_func`` (the pure-numpy path with identical semantics) runs either way. The allocators' kernels and the
oracle's branch and bound compile through it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["HAVE_NUMBA", "njit"]


def _plain(*args: Any, **kwargs: Any) -> Callable[[Any], Any]:
    """numba's ``njit(...)`` decorator shape, returning the function itself (with ``.py_func``)."""

    def wrap(f: Any) -> Any:
        f.py_func = f
        return f

    return wrap


# Either numba's njit or the plain stand-in: one name, two implementations, so its type is the common one.
njit: Callable[..., Any]
try:
    if os.environ.get("FATIGUE_AUCTION_NO_NUMBA") == "1":
        raise ImportError("numba disabled by FATIGUE_AUCTION_NO_NUMBA=1")
    import numba

    njit = numba.njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False
    njit = _plain
