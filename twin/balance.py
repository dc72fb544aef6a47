"""How a cell's layout shares the robots' work: which robot reaches which robot station (each robot's IK from its
own base, as the cell solves it when built), and the robot-hours of work per hour each robot would do if it took
every arriving task of the stations it alone reaches (``robot_s / mean_interarrival_s`` times the demand, from the
scenario's task table). A layout is judged by it before any episode runs: the figure is the robots' share of the
work the task table offers, not what an allocation gives them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fatigue_auction.twin.layout import CellLayout, agent_name
from fatigue_auction.twin.robot import Robot
from fatigue_auction.twin.scenario import Scenario
from fatigue_auction.twin.sim import Simulator
from fatigue_auction.twin.workflow import WorkflowConfig


@dataclass(frozen=True)
class RobotBalance:
    """Per robot, the robot stations its IK reaches and its robot-hours of work per hour; the work of stations
    that several robots reach (``shared``, by station: shared between them by the allocation) and of arriving
    tasks no robot reaches (``unreached``)."""

    reaches: tuple[frozenset[str], ...]
    load: tuple[float, ...]
    shared: dict[str, float]
    unreached: dict[str, float]


def robot_reach(layout: CellLayout) -> tuple[frozenset[str], ...]:
    """Per robot, the layout's robot stations whose tool point its IK reaches from its base (seeded from the home
    pose, as the cell's), in a simulator of its own with nothing but the arms."""
    sim = Simulator(gui=False)
    try:
        home = np.radians(layout.robot_home_deg)
        reach = []
        for i, base in enumerate(layout.robot_bases[: layout.robots]):
            robot = Robot(sim, base, layout.speed_fraction, layout.energy_sample_hz, agent_name("robot", i))
            reach.append(
                frozenset(name for name, st in layout.robot_stations.items() if robot.ik(st.tool, home).problem is None)
            )
        return tuple(reach)
    finally:
        sim.close()


def robot_balance(scenario: Scenario) -> RobotBalance:
    """The robots' share of the arriving work of ``scenario`` at its demand (:class:`RobotBalance`)."""
    layout = CellLayout.from_scenario(scenario)
    workflow = WorkflowConfig.from_scenario(scenario)
    reaches = robot_reach(layout)
    load = [0.0] * len(reaches)
    shared: dict[str, float] = {}
    unreached: dict[str, float] = {}
    for name in workflow.arriving:
        task = workflow.tasks[name]
        if not task.robot_station:
            continue
        hours = task.robot_s / task.mean_interarrival_s * workflow.demand  # robot-hours per hour
        by = [i for i, r in enumerate(reaches) if task.robot_station in r]
        if not by:
            unreached[task.robot_station] = unreached.get(task.robot_station, 0.0) + hours
        elif len(by) > 1:
            shared[task.robot_station] = shared.get(task.robot_station, 0.0) + hours
        else:
            load[by[0]] += hours
    return RobotBalance(reaches, tuple(load), shared, unreached)
