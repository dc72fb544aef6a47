"""Coalition bids (one bid that uses the capacity of several agents, e.g. an operator and a robot on a
collaborative task): the instance's agent CSR and its validation, a hand-solved instance, every allocator's
feasibility, the compiled against the step-by-step paths, the LP relaxation's capacity rows, CATS round trips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from wdp_strategies import instances, random_instances, subset_optimum

from fatigue_auction.allocators import ALLOCATORS, Bid, InstanceError, WDPInstance, local_search, los, lp_greedy, paper
from fatigue_auction.allocators.cats import CatsFormatError, format_cats, parse_cats
from fatigue_auction.allocators.greedy import BACKENDS, State, fill, order_by, paper_scores
from fatigue_auction.allocators.local_search import improve
from fatigue_auction.allocators.lp_greedy import LP_EPS, exact_lp_relaxation, lp_relaxation
from fatigue_auction.allocators.reference import literal_greedy

INF = math.inf
H0, H1, R = 0, 1, 2  # two operators and a robot


def hand_solved() -> WDPInstance:
    """Operators H0, H1 and the robot R, 10 s of capacity each; the joint bid (H0 with R on task 0) uses 6 s of
    both, so it excludes the robot's bundle {1, 2} (6 s: 12 > 10) and its task 3 (5 s: 11 > 10), and H0's task 3
    (5 s: 11 > 10), all through capacity."""
    return WDPInstance.from_bids(
        4,
        [
            Bid(H0, [0], 6.0, 6.0, partners=(R,)),  # 0: joint, H0 + R on task 0
            Bid(R, [1, 2], 11.6, 6.0),  # 1: the robot's bundle
            Bid(R, [3], 2.5, 5.0),  # 2
            Bid(H1, [1], 2.0, 5.0),  # 3
            Bid(H1, [2], 1.5, 5.0),  # 4
            Bid(H0, [0], 1.0, 4.0),  # 5: H0 alone on task 0
            Bid(H0, [3], 0.8, 5.0),  # 6
        ],
        capacities=[10.0, 10.0, 10.0],
    )


# ---------------------------------------------------------------------------- the instance
def test_agent_csr_of_coalition_bids():
    inst = hand_solved()
    assert inst.has_coalitions and inst.n_agents == 3
    assert inst.bid_agent.tolist() == [0, 2, 2, 1, 1, 0, 0]  # the lead agents, as every reader had them
    assert inst.bid_agent_ptr.tolist() == [0, 2, 3, 4, 5, 6, 7, 8]
    assert inst.bid_agents.tolist() == [0, 2, 2, 2, 1, 1, 0, 0]
    assert inst.agents_of(0).tolist() == [H0, R] and inst.agents_of(1).tolist() == [R]
    assert inst.bids()[0] == Bid(H0, [0], 6.0, 6.0, -1, (R,)) and inst.bids()[0].agents == (H0, R)
    assert inst.bids()[1].partners == ()
    assert (
        WDPInstance.from_bids(4, inst.bids(), capacities=inst.capacities).bid_agents.tolist()
        == inst.bid_agents.tolist()
    )
    for name in ("bid_agent_ptr", "bid_agents"):
        with pytest.raises(ValueError):
            getattr(inst, name)[0] = 1
    # The joint bid and the robot's bundle together use 12 s of the robot's 10.
    assert inst.violations([0, 1]) == ["agent 2 uses 12.0 > capacity 10.0"] and not inst.is_feasible([0, 1])
    assert inst.agent_usage([0, 3, 4]).tolist() == [6.0, 10.0, 6.0] and inst.is_feasible([0, 3, 4])
    # Without capacities, n_agents counts the partners too.
    assert WDPInstance.from_bids(1, [Bid(0, [0], 1.0, partners=(3,))]).n_agents == 4


def test_single_agent_instances_share_the_trivial_agent_csr():
    a = WDPInstance.from_bids(3, [(0, [0], 1.0), (1, [1, 2], 2.0)])
    b = WDPInstance.from_bids(3, [(1, [0], 1.0), (0, [2], 2.0)])
    assert not a.has_coalitions and a.bid_agents is a.bid_agent
    assert a.bid_agent_ptr.tolist() == [0, 1, 2] and np.shares_memory(a.bid_agent_ptr, b.bid_agent_ptr)
    assert not a.bid_agent_ptr.flags.writeable
    assert a.kernel_agents[0] is None and a.kernel_agents[1] is a.bid_agent
    # A coalition-free CSR given explicitly is no coalition either.
    c = WDPInstance(3, 2, [0, 1], [0, 1, 3], [0, 1, 2], [1.0, 2.0], [0.0, 0.0], [INF, INF], [-1, -1], [0, 1, 2], [0, 1])
    assert not c.has_coalitions and c.bids() == a.bids()
    big = WDPInstance.from_bids(1, [(0, [0], 1.0)] * 300)
    assert big.bid_agent_ptr.tolist() == list(range(301)) and not big.bid_agent_ptr.flags.writeable


def test_trusted_instances_take_coalitions():
    inst = hand_solved()
    t = WDPInstance.trusted(
        inst.n_tasks,
        inst.n_agents,
        inst.bid_agent,
        inst.bid_ptr,
        inst.bid_tasks,
        inst.values,
        inst.durations,
        inst.capacities,
        frozen=True,
        bid_agent_ptr=inst.bid_agent_ptr,
        bid_agents=inst.bid_agents,
    )
    assert t.has_coalitions and t.bids() == inst.bids()
    for allocate in ALLOCATORS.values():
        assert allocate(t).winners.tolist() == allocate(inst).winners.tolist()
    plain = WDPInstance.trusted(
        inst.n_tasks,
        inst.n_agents,
        inst.bid_agent,
        inst.bid_ptr,
        inst.bid_tasks,
        inst.values,
        inst.durations,
        inst.capacities,
        frozen=True,
    )
    assert not plain.has_coalitions and plain.bid_agent_ptr.tolist() == list(range(8))


@pytest.mark.parametrize(
    "bids, caps, needle",
    [
        ([Bid(0, [0], 1.0, partners=(3,))], [1.0, 1.0, 1.0], "bid 0: agent 3 out of range 0..2"),
        ([(0, [0], 1.0), Bid(1, [1], 1.0, partners=(-1,))], [1.0, 1.0], "bid 1: agent -1 out of range 0..1"),
        ([(0, [0], 1.0), Bid(1, [1], 1.0, partners=(0, 1))], [1.0, 1.0], "bid 1: agent 1 named twice in the coalition"),
        ([Bid(0, [0], 1.0, partners=(2, 2))], [1.0, 1.0, 1.0], "bid 0: agent 2 named twice"),
        ([(0, [0], 1.0, 0.0, -1, 5)], None, "bid 0: expected (agent, tasks, value[, duration[, xor[, partners]]])"),
    ],
)
def test_coalition_validation_names_the_bid(bids, caps, needle):
    with pytest.raises(InstanceError) as err:
        WDPInstance.from_bids(3, bids, capacities=caps)
    assert needle in str(err.value)


def test_agent_csr_arrays_are_validated():
    base = (3, 2, [0, 1], [0, 1, 2], [0, 1], [1.0, 1.0], [0.0, 0.0], [INF, INF], [-1, -1])
    with pytest.raises(InstanceError, match="give both"):
        WDPInstance(*base, [0, 1, 2])
    with pytest.raises(InstanceError, match="bid_agent_ptr: must have length m\\+1 = 3"):
        WDPInstance(*base, [0, 2], [0, 1])
    with pytest.raises(InstanceError, match="bid 1: no agent"):
        WDPInstance(*base, [0, 2, 2], [0, 1])
    with pytest.raises(InstanceError, match="bid 1: bid_agents must list the lead agent bid_agent\\[j\\] = 1 first"):
        WDPInstance(*base, [0, 1, 3], [0, 0, 1])
    assert WDPInstance(*base, [0, 1, 3], [0, 1, 0]).has_coalitions


# ---------------------------------------------------------------------------- hand-solved
def test_hand_solved_coalition_instance():
    inst = hand_solved()
    # Optimum: the robot's bundle (6 s of R) with H0 alone on task 0 and on task 3 (4 + 5 = 9 s of H0):
    # 11.6 + 1.0 + 0.8 = 13.4. The joint bid's best allocation is the joint bid with H1's tasks 1 and 2:
    # 6.0 + 2.0 + 1.5 = 9.5 (R's and H0's tasks 3 no longer fit).
    assert subset_optimum(inst) == pytest.approx(13.4)
    # b/|S|: joint 6.0, bundle 5.8, R's task 3 2.5, H1 2.0, 1.5, H0 1.0, 0.8. The joint bid wins first; the
    # bundle (12 s of R), R's task 3 (11 s) and, after H1's two tasks, H0's task 3 (11 s of H0) do not fit.
    a = paper(inst)
    assert a.winners.tolist() == [0, 3, 4] and a.welfare == pytest.approx(9.5)
    assert literal_greedy(inst).tolist() == [0, 3, 4]
    # b/sqrt(|S|): the bundle first (8.20); then the joint bid does not fit R (12 s); R's task 3 neither
    # (11 s); H1's tasks are taken; H0 takes task 0 (4 s) and task 3 (9 s): the optimum.
    b = los(inst)
    assert b.winners.tolist() == [1, 5, 6] and b.welfare == pytest.approx(13.4)
    assert local_search(inst).winners.tolist() == [1, 5, 6]
    assert lp_greedy(inst).winners.tolist() == [1, 5, 6]
    for backend in BACKENDS:
        for allocate in (paper, los, local_search, lp_greedy):
            assert allocate(inst, backend=backend).winners.tolist() == allocate(inst).winners.tolist()


def test_local_search_evicts_a_coalition_by_the_capacity_of_one_of_its_agents():
    # From the paper greedy's allocation {joint, H1's 1, H1's 2} (9.5): inserting the robot's bundle (11.6)
    # evicts H1's bids (shared tasks, 3.5) and then, R still 12 s > 10, R's cheapest winner: the joint bid
    # (6.0): 11.6 > 9.5, and the refill adds H0's tasks 0 and 3: the optimum 13.4.
    inst = hand_solved()
    for backend in BACKENDS:
        order = order_by(paper_scores(inst), backend)
        state = State(inst)
        fill(inst, order, state, backend)
        assert np.flatnonzero(state.chosen).tolist() == [0, 3, 4]
        improve(inst, order, state, backend)
        assert np.flatnonzero(state.chosen).tolist() == [1, 5, 6]
        assert state.used.tolist() == [9.0, 0.0, 6.0]


def test_local_search_inserting_a_coalition_checks_every_agent():
    # Inserting the joint bid into {bundle, H0's 0, H0's 3}: task 0 evicts H0's bid (4 s of H0 back), H0 still
    # overflows (9 - 4 + 6 = 11 > 10): H0's cheapest other winner goes (0.8); R overflows (6 + 6 = 12 > 10):
    # R's cheapest, the bundle (11.6), would go too, a loss of 13.4 > 6.0: rejected, nothing changes.
    inst = hand_solved()
    order = np.array([1, 5, 6, 0, 2, 3, 4])
    for backend in BACKENDS:
        state = State(inst)
        fill(inst, order, state, backend)
        improve(inst, order, state, backend)
        assert np.flatnonzero(state.chosen).tolist() == [1, 5, 6] and state.used.tolist() == [9.0, 0.0, 6.0]


def test_a_coalition_that_fits_one_agent_but_not_the_other_never_wins():
    # The joint bid fits the robot (3 s of 5) but not the operator (3 s of 2): only the robot's own bid wins.
    inst = WDPInstance.from_bids(
        2, [Bid(0, [0, 1], 9.0, 3.0, partners=(1,)), Bid(1, [0], 1.0, 3.0)], capacities=[2.0, 5.0]
    )
    for allocate in ALLOCATORS.values():
        assert allocate(inst).winners.tolist() == [1]
    assert subset_optimum(inst) == 1.0


# ---------------------------------------------------------------------------- properties
def check_feasible(inst):
    results = {name: allocate(inst) for name, allocate in ALLOCATORS.items()}
    for name, a in results.items():
        assert inst.violations(a.winners) == [] and inst.is_feasible(a.winners), name
        # Independently of the instance's checks: tasks at most once, every agent's capacity over the
        # winning bids that name it.
        bids = [inst.bids()[j] for j in a.winners.tolist()]
        tasks = [t for b in bids for t in b.tasks]
        assert len(tasks) == len(set(tasks)), name
        for agent in range(inst.n_agents):
            used = sum(b.duration for b in bids if agent in b.agents)
            assert used <= inst.capacities[agent] * (1 + 1e-9), name
        assert a.welfare == pytest.approx(inst.welfare(a.winners))
    assert results["local_search"].welfare >= max(results["paper"].welfare, results["los"].welfare) - 1e-9


@pytest.mark.slow
@settings(max_examples=500, deadline=None)
@given(instances(max_tasks=10, max_bids=30, coalitions=0.4))
def test_every_allocator_is_feasible_with_coalitions(inst):
    check_feasible(inst)


def test_every_allocator_is_feasible_on_2000_seeded_coalition_instances():
    for inst in random_instances(2000, seed=12, coalitions=0.3, n_agents=3):
        check_feasible(inst)


@settings(max_examples=300, deadline=None)
@given(instances(max_tasks=6, max_bids=10, coalitions=0.5), st.lists(st.integers(0, 9), max_size=6, unique=True))
def test_is_feasible_agrees_with_violations_and_usage_with_coalitions(inst, winners):
    w = np.array([j for j in winners if j < inst.n_bids], dtype=np.int64)
    assert inst.is_feasible(w) == (inst.violations(w) == [])
    used = np.zeros(inst.n_agents)
    for j in w.tolist():
        for a in inst.bids()[j].agents:
            used[a] += inst.durations[j]
    assert inst.agent_usage(w).tolist() == pytest.approx(used.tolist())


@settings(max_examples=150, deadline=None)
@given(instances(max_tasks=6, max_bids=10, coalitions=0.5))
def test_no_allocator_beats_the_subset_optimum_with_coalitions(inst):
    best = subset_optimum(inst)
    for allocate in ALLOCATORS.values():
        assert allocate(inst).welfare <= best + 1e-9


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(instances(max_tasks=8, max_bids=20, coalitions=0.4))
def test_sort_once_equals_literal_rescanning_with_coalitions(inst):
    assert paper(inst).winners.tolist() == literal_greedy(inst).tolist()
    assert los(inst).winners.tolist() == literal_greedy(inst, lambda v, s: v / math.sqrt(s)).tolist()


@pytest.mark.slow
@pytest.mark.skipif(len(BACKENDS) < 2, reason="numba not installed")
@settings(max_examples=300, deadline=None)
@given(instances(max_tasks=8, max_bids=20, coalitions=0.4))
def test_compiled_and_step_by_step_paths_agree_with_coalitions(inst):
    for allocate in (paper, los, local_search, lp_greedy):
        a, b = allocate(inst, backend="numba"), allocate(inst, backend="python")
        assert a.winners.tolist() == b.winners.tolist() and a.welfare == b.welfare
    a, b = local_search(inst), local_search(inst, time_budget=1e9)
    assert a.winners.tolist() == b.winners.tolist() and a.welfare == b.welfare


@settings(max_examples=60, deadline=None)
@given(instances(max_tasks=8, max_bids=16, coalitions=0.5))
def test_approximate_lp_respects_every_agents_capacity_row(inst):
    from fatigue_auction.oracle import lp_bound

    if inst.n_bids == 0:
        return
    exact = lp_bound(inst)  # the oracle's HiGHS model
    assert inst.values @ exact_lp_relaxation(inst) == pytest.approx(exact, rel=1e-7, abs=1e-7)
    sol = lp_relaxation(inst)
    tol = 1e-7 * max(1.0, exact)
    for x in (sol.x, exact_lp_relaxation(inst)):
        used = np.zeros(inst.n_agents)
        for j in range(inst.n_bids):
            used[inst.agents_of(j)] += inst.durations[j] * x[j]
        assert np.all(used <= inst.capacities * (1 + 1e-9) + 1e-9)
    assert sol.lower <= exact + tol and sol.upper >= exact - tol and sol.lower >= (1 - LP_EPS) * exact - tol


# ---------------------------------------------------------------------------- CATS
def test_cats_round_trip_with_coalitions():
    inst = hand_solved()
    text = format_cats(inst)
    assert "%! bid 0 0 6.0 2\n" in text and "%! bid 1 2 6.0\n" in text  # id, lead agent, duration, partners
    back = parse_cats(text)
    assert back.has_coalitions and back.bids() == inst.bids()
    for name in ("bid_agent", "bid_agent_ptr", "bid_agents", "capacities", "durations", "values", "xor_group"):
        assert np.array_equal(getattr(back, name), getattr(inst, name)), name
    for inst in random_instances(30, seed=13, coalitions=0.4, n_agents=4):
        back = parse_cats(format_cats(inst))
        assert back.bids() == inst.bids() and np.array_equal(back.capacities, inst.capacities)


def test_bundled_cats_files_written_before_coalitions_read_as_before():
    from pathlib import Path

    import fatigue_auction.allocators.examples as examples
    from fatigue_auction.allocators.cats import read_cats

    files = sorted(Path(examples.__file__).parent.glob("*.txt"))
    assert len(files) >= 5
    for path in files:
        inst = read_cats(path)
        assert not inst.has_coalitions and inst.bid_agents is inst.bid_agent
        assert format_cats(parse_cats(format_cats(inst))) == format_cats(inst)


def test_cats_partner_errors_name_file_and_line():
    body = "goods 1\nbids 1\n%! agents 2\n%! bid 0 0 1.0 x\n0 1.0 0 #\n"
    with pytest.raises(CatsFormatError, match="<string>:4: bad extension line"):
        parse_cats(body)
    with pytest.raises(CatsFormatError, match="bid 0: agent 0 named twice"):
        parse_cats("goods 1\nbids 1\n%! agents 2\n%! bid 0 0 1.0 0\n0 1.0 0 #\n")
    with pytest.raises(CatsFormatError, match=r"bid 0: agent 5 out of range 0\.\.1"):
        parse_cats("goods 1\nbids 1\n%! agents 2\n%! bid 0 0 1.0 5\n0 1.0 0 #\n")
