"""The station interlock in the shift cell, the floor driven by hand: it reads where the arms physically are
(a robot sent home holds its station until its arm is there), and a station holds one operator at a time (an
idle operator standing at a station another waits for makes room)."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.cell import Cell
from fatigue_auction.twin.episode_config import AgentsConfig
from fatigue_auction.twin.floor import Assignment, Floor, agents_of
from fatigue_auction.twin.layout import HOME
from fatigue_auction.twin.scenario import Scenario, load_scenario
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig

H = 0.1
STATIONS = ("station_1", "station_2", "station_3", "station_4", "station_5")


def only(station: str, scenario: str = "shift", **overrides) -> Scenario:
    """The shift scenario (or its variant ``scenario``) with tasks arriving at ``station`` only, every 5 s on
    average."""
    rates = {f"workflow.tasks.{s}.mean_interarrival_s": 5.0 if s == station else 0.0 for s in STATIONS}
    return load_scenario(scenario).with_overrides(rates | overrides)


@pytest.fixture(scope="module")
def shift_cell():
    with Cell(load_scenario("shift")) as c:
        yield c


@pytest.fixture(scope="module")
def fasten_only_cell():
    """The cell's first layout, whose part-transfer pose is robot 0's, its tool 5 cm from the operator's work
    point (the shared layout moved it behind robot 1)."""
    with Cell(load_scenario("shift_fasten_only")) as c:
        yield c


def floor_of(scenario: Scenario, cell: Cell) -> tuple[Floor, Workflow]:
    workflow = Workflow(WorkflowConfig.from_scenario(scenario), np.random.default_rng(0))
    agents = agents_of(3, 2)
    floor = Floor(agents, scenario.section("agents", AgentsConfig), 1, [1.0] * 3, workflow, cell, cell.reset(0))
    return floor, workflow


def step(floor: Floor, cell: Cell, cycle: int, queues: dict[int, list[int]]) -> str:
    """One cycle of the floor with the given queues; the cycle's class."""
    floor.assign(Assignment(queues, {}))
    robots, humans = floor.dispatch(cycle * H, {a.index: 0.2 for a in floor.agents if a.kind is AgentKind.HUMAN})
    obs = cell.advance(H, robots=robots, humans=humans)
    floor.observe(obs)
    floor.complete((cycle + 1) * H)
    floor.check_conservation(cycle)
    return obs.cycle_class


def test_a_robot_sent_home_holds_its_station_until_its_arm_is_home(fasten_only_cell):
    """In the first layout robot 0 does a part transfer task at its pose (its tool 5 cm from the operator's
    work point); then operator 1 waits for the next one at that station: the robot is sent home, and the
    operator starts only when the arm has arrived (counted home the moment it was sent, the operator was
    dispatched at once)."""
    shift_cell = fasten_only_cell
    floor, workflow = floor_of(only("station_2", "shift_fasten_only"), shift_cell)
    human, robot = floor.agents[1], floor.agents[3]
    first = second = None
    started_with: tuple[str, ...] | None = None
    travelled_home = False
    classes = []
    for cycle in range(3000):
        workflow.release_due(cycle * H)
        pending = workflow.pending()
        if first is None and pending:
            first = pending[0]
        done_first = first is not None and workflow.tasks[first].state == State.DONE
        if done_first and second is None and pending:
            second = pending[0]
        queues = {robot.index: [first] if first is not None and not done_first and robot.current is None else []}
        if second is not None and human.current is None and workflow.tasks[second].state == State.READY:
            queues[human.index] = [second]
        classes.append(step(floor, shift_cell, cycle, queues))
        places = shift_cell.robot_places(0)
        travelled_home |= HOME in places and "part_transfer" in places
        if second is not None and human.current == second and started_with is None:
            started_with = places
        if second is not None and workflow.tasks[second].state == State.DONE:
            break
    assert first is not None and second is not None and workflow.tasks[second].state == State.DONE
    assert travelled_home  # the robot was parked
    assert started_with == (HOME,)  # the operator started when the arm was home, not before
    assert "collision" not in classes


def test_a_station_holds_one_operator_and_an_idle_one_makes_room(shift_cell):
    """Operators 0 and 2 each wait for a quality-inspection task while operator 1 stands idle at that
    station: operator 1 walks away, and the two work there one after the other, never together."""
    scenario = only(
        "station_3", **{"cell.human_starts": ["material_delivery", "quality_inspection", "hmi_supervision"]}
    )
    with Cell(scenario) as cell:
        floor, workflow = floor_of(scenario, cell)
        h0, h1, h2 = floor.agents[:3]
        mine: dict[int, int] = {}
        together = 0
        for cycle in range(4000):
            workflow.release_due(cycle * H)
            for a in (h0, h2):
                if a.index not in mine:
                    free = [i for i in workflow.pending() if i not in mine.values()]
                    if free:
                        mine[a.index] = free[0]
            queues = {i: [task] for i, task in mine.items() if workflow.tasks[task].state == State.READY}
            step(floor, cell, cycle, queues)
            at_work = [a for a in (h0, h1, h2) if a.current is not None and a.station == "quality_inspection"]
            together += len(at_work) > 1
            if len(mine) == 2 and all(workflow.tasks[t].state == State.DONE for t in mine.values()):
                break
        assert len(mine) == 2 and all(workflow.tasks[t].state == State.DONE for t in mine.values())
        assert together == 0
        assert floor.place(h1) != "quality_inspection"  # it made room
        starts = sorted(workflow.tasks[t].start_t for t in mine.values())
        first_done = min(workflow.tasks[t].done_t for t in mine.values())
        assert starts[1] >= first_done  # one after the other
