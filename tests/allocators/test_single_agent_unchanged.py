"""Single-agent instances allocate exactly as before coalition bids existed: every allocator's winners and
welfare (bit for bit), the branch and bound's search and the IP model's arrays, against results recorded from
the code before the change (data/single_agent_allocations.json, written by data/record_single_agent.py)."""

import json
from pathlib import Path

import pytest
from wdp_strategies import instance_digest, model_digest, recorded_cases

from fatigue_auction.allocators import ALLOCATORS
from fatigue_auction.allocators.local_search import local_search
from fatigue_auction.oracle.branch_bound import TIE_TOL, branch_and_bound
from fatigue_auction.oracle.model import ip_arrays

RECORDED = json.loads((Path(__file__).parent / "data" / "single_agent_allocations.json").read_text())["cases"]
CASES = recorded_cases()


def test_every_recorded_case_is_drawn():
    assert [name for name, _ in CASES] == list(RECORDED)


@pytest.mark.parametrize("name, inst", CASES, ids=[name for name, _ in CASES])
def test_single_agent_results_are_the_recorded_ones(name, inst):
    rec = RECORDED[name]
    # A different instance means the generators changed, not the allocators: re-record then.
    assert instance_digest(inst) == rec["digest"], "the seeded instance changed"
    for a, allocate in ALLOCATORS.items():
        runs = [allocate(inst, backend=b) for b in ("numba", "python")]
        if a == "local_search":
            runs.append(local_search(inst, time_budget=1e9))
        for r in runs:
            assert [r.winners.tolist(), r.welfare] == rec[a], a
    if "branch_and_bound" in rec:
        s = branch_and_bound(inst, ALLOCATORS["paper"](inst).winners, tie_tol=TIE_TOL)
        assert [s.winners.tolist(), s.complete, s.nodes, s.tied] == rec["branch_and_bound"]
    assert model_digest(ip_arrays(inst)) == rec["ip_arrays"]
    assert model_digest(ip_arrays(inst, all_capacity_rows=True)) == rec["ip_arrays/all"]
