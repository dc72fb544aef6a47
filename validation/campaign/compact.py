"""The results forms: what an episode writes. ``full`` (the default) writes every table of the episode log;
``compact`` writes what the reports read, small enough for a shift study to be committed.

Compact, per episode:

- the summary (``summaries/``, ``episodes.parquet``) exactly as in the full form: it is computed from the
  full-resolution log before anything is left out, so peaks, shares above the threshold and rates are those of
  every cycle;
- ``trace`` in place of ``cycles``: the fatigue columns and the semaphore binned over :data:`TRACE_STEP_S` of
  simulated time (``trace_every`` cycles), each bin holding its **maximum** (a plot keeps every peak; a mean
  would flatten them) at the bin's first cycle and time;
- ``rounds`` without the instance (the per-bid lists that let a round be re-solved), keeping every per-round
  statistic and ``bid_partner`` (the shift report tells rounds with joint bids by it);
- ``tasks``, ``proposals`` and ``round_timings`` as in the full form;
- no ``cycles`` and no ``timings`` (one row per cycle: the bulk of a full episode's bytes), and no ``decisions``
  (one row per winning bid with its utility's terms: after the cycles, the largest table of a shift; the
  report's "Why the winners won" needs the full form).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

FULL, COMPACT = "full", "compact"
FORMS = (FULL, COMPACT)
# The trace's bin, in simulated seconds (100 cycles at the default 10 Hz): an 8-hour shift is 2880 points, more
# than the shift report draws (it bins again to at most 1000), and the bin is far below a fatigue time constant.
TRACE_STEP_S = 10.0
# The rounds columns a compact episode leaves out: the instance in CSR form (bid lists, capacities).
INSTANCE_COLUMNS = ("task_ids", "bid_agent", "bid_ptr", "bid_tasks", "bid_values", "bid_durations", "capacities")
# The tables only a compact episode writes, and those it does not write.
COMPACT_ONLY = ("trace",)
LEFT_OUT = ("cycles", "timings", "decisions")


def check_form(form: object, where: str = "results") -> str:
    """``form`` if it is one of :data:`FORMS`; ValueError naming ``where`` otherwise."""
    if form not in FORMS:
        raise ValueError(f"{where}: must be one of {', '.join(FORMS)}, got {form!r}")
    return str(form)


def trace_every(h: float) -> int:
    """Cycles per trace bin at communication step ``h`` (s): :data:`TRACE_STEP_S` / h, at least 1."""
    return max(1, round(TRACE_STEP_S / h))


def _traced(name: str) -> bool:
    return name in ("t", "fatigue", "semaphore") or name.startswith("fatigue_") or name.endswith("_fatigue")


def trace_columns(cycles: Mapping[str, Any], h: float) -> dict[str, np.ndarray]:
    """The ``trace`` table's columns from the per-cycle columns ``cycles`` (as written: a scenario that keeps
    only the semaphore has no fatigue columns here either): bins of :func:`trace_every` consecutive cycles, the
    last one possibly shorter; ``cycle`` and ``t`` of each bin's first cycle, every other column its maximum."""
    cycle = np.asarray(cycles["cycle"])
    every = trace_every(h)
    starts = np.arange(0, cycle.size, every)
    out: dict[str, np.ndarray] = {"cycle": cycle[starts]}
    for name, values in cycles.items():
        if name == "cycle" or not _traced(name):
            continue
        x = np.asarray(values)
        out[name] = x[starts] if name == "t" else (np.maximum.reduceat(x, starts) if x.size else x)
    return out


def compact_rounds(rounds: Mapping[str, Any]) -> dict[str, Any]:
    """The rounds columns a compact episode keeps (all but :data:`INSTANCE_COLUMNS`)."""
    return {k: v for k, v in rounds.items() if k not in INSTANCE_COLUMNS}
