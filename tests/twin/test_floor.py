"""The floor on its own, without the auction: told what each agent works through, it starts the work, sets
the humans' loads, finishes what the cell reports done and keeps every task accounted for."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.allocators.agents import AgentKind
from fatigue_auction.twin.episode_config import AgentsConfig
from fatigue_auction.twin.floor import Assignment, Floor, agents_of
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.twin.workflow import State, Workflow, WorkflowConfig

H = 0.1


def test_the_floor_makes_a_product_from_a_fixed_assignment(cell):
    """Each of the first product's tasks to the agent of its type's static mode (the paper's cell: one
    human, one robot), queued as the tasks become ready: the product is done, every task by that agent, and
    a human's FMU load is its task's exactly while the cell reports it working."""
    scenario = load_scenario().with_overrides({"workflow.max_products_in_flow": 1})
    config = WorkflowConfig.from_scenario(scenario)
    workflow = Workflow(config, np.random.default_rng(0))
    agents = agents_of(1, 1)
    human, robot = agents
    floor = Floor(agents, scenario.section("agents", AgentsConfig), 1, [1.0], workflow, cell, cell.reset(0))
    loads: dict[int, dict[str, float]] = {}
    done = []
    for cycle in range(3000):
        t = cycle * H
        workflow.release_due(t)
        queued = {a.index: list(a.queue) for a in agents}
        for task_id in workflow.pending():
            if all(task_id not in q for q in queued.values()):
                mode = config.tasks[workflow.tasks[task_id].type].baseline
                queued[(human if mode == "human" else robot).index].append(task_id)
        floor.assign(Assignment(queued, {}))
        robots, humans = floor.dispatch(t, {human.index: 0.1})
        loads.update(floor.load_changes())
        # The loads follow the activity the cell reported for the last step.
        if human.current is not None and floor.obs.humans[0].working:
            assert loads[human.index] == floor.task_loads(human.current) != {}
        else:
            assert loads[human.index] == {}
        floor.observe(cell.advance(H, robots=robots, humans=humans))
        done += floor.complete((cycle + 1) * H)[1]
        floor.check_conservation(cycle)
        if workflow.products_done:
            break
    assert workflow.products_done == 1 and len(done) == len(config.tasks)
    assert {f.task.type for f in done} == set(config.tasks)
    for f in done:
        assert f.kind == config.tasks[f.task.type].baseline
        assert f.agent_id == (human.id if f.kind == AgentKind.HUMAN else robot.id)
        assert f.task.state == State.DONE and f.task.ready_t <= f.task.start_t < f.task.done_t
    assert human.current is None and robot.current is None


def test_an_assignment_replaces_every_queue(cell):
    scenario = load_scenario()
    workflow = Workflow(WorkflowConfig.from_scenario(scenario), np.random.default_rng(0))
    agents = agents_of(1, 2)
    floor = Floor(agents, scenario.section("agents", AgentsConfig), 1, [1.0], workflow, cell, cell.reset(0))
    floor.assign(Assignment({0: [3, 1], 2: [3]}, {3: (0, 2)}))
    assert [a.queue for a in agents] == [[3, 1], [], [3]] and floor.joint_queued == {3: (0, 2)}
    floor.assign(Assignment({1: [4]}, {}))
    assert [a.queue for a in agents] == [[], [4], []] and floor.joint_queued == {}


@pytest.mark.parametrize("factor", [1.0, 1.25])
def test_a_humans_work_time_is_the_workflows_times_its_own_factor(cell, factor):
    scenario = load_scenario()
    config = WorkflowConfig.from_scenario(scenario)
    workflow = Workflow(config, np.random.default_rng(0))
    agents = agents_of(1, 1)
    floor = Floor(agents, scenario.section("agents", AgentsConfig), 2, [factor], workflow, cell, cell.reset(0))
    assert floor.work_s(agents[0], 10.0, 0.3) == pytest.approx(config.human_duration(10.0, 0.3, 2) * factor)
