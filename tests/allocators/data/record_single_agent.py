"""Record every allocator's, the branch and bound's and the IP model's result on ``recorded_cases()``
(tests/wdp_strategies.py) into the fixture of tests/allocators/test_single_agent_unchanged.py.

It was run once, at the commit before coalition bids (``recorded_at`` in the file); re-run it only when a
deliberate change of an allocator changes its results on single-agent instances:

    python tests/allocators/data/record_single_agent.py tests/allocators/data/single_agent_allocations.json
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from wdp_strategies import instance_digest, model_digest, recorded_cases

from fatigue_auction.allocators import ALLOCATORS
from fatigue_auction.allocators.local_search import local_search
from fatigue_auction.oracle.branch_bound import TIE_TOL, branch_and_bound
from fatigue_auction.oracle.model import ip_arrays


def record() -> dict:
    commit = subprocess.run(
        ["git", "-C", str(Path(__file__).parent), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()  # a recording names the commit it was made at
    out: dict = {"recorded_at": commit, "cases": {}}
    for name, inst in recorded_cases():
        rec: dict = {"digest": instance_digest(inst), "n_bids": inst.n_bids}
        for a, allocate in ALLOCATORS.items():
            # Both backends (and local search's step-by-step path) agree; one result is stored.
            runs = [allocate(inst, backend=b) for b in ("numba", "python")]
            if a == "local_search":
                runs.append(local_search(inst, time_budget=1e9))
            got = {(tuple(r.winners.tolist()), r.welfare) for r in runs}
            assert len(got) == 1, (name, a, got)
            ((winners, welfare),) = got
            rec[a] = [list(winners), welfare]
        if inst.n_bids <= 24:
            s = branch_and_bound(inst, ALLOCATORS["paper"](inst).winners, tie_tol=TIE_TOL)
            rec["branch_and_bound"] = [s.winners.tolist(), s.complete, s.nodes, s.tied]
        rec["ip_arrays"] = model_digest(ip_arrays(inst))
        rec["ip_arrays/all"] = model_digest(ip_arrays(inst, all_capacity_rows=True))
        out["cases"][name] = rec
    return out


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(json.dumps(record(), separators=(",", ":")) + "\n")
