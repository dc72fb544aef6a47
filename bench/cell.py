"""Benchmark: the cost of one 100 ms cell cycle and of planning a robot task.

The workload keeps the arm moving between pick, place and fasten while the human walks back and forth
between the stations nearest the robot (part transfer, quality inspection), so the separation stays inside
the slow-down distance and every sub-step is measured. Targets: median cycle <= 300 us with sub-step checks
on; planning a cached task <= 100 us. The same loop runs in a cell of two robots and two humans (robot 1
beside the first, fastening next to human 1 at packaging) for the cost of more agents. Last line: one
JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fatigue_auction.twin.cell import Cell, HumanCommand, RobotCommand
from fatigue_auction.twin.scenario import load_scenario

ROBOT_LOOPS = (("pick", "place", "fasten"), ("fasten", "home"))
HUMAN_LOOPS = (("quality_inspection", "part_transfer"), ("packaging", "quality_inspection"))


def run_cycles(cell: Cell, cycles: int) -> tuple[np.ndarray, np.ndarray, dict[str, int], np.ndarray]:
    """Time ``cycles`` steps of the workload: wall and CPU microseconds per step, verdict counts, and which
    steps had an arm moving and its closest human walking inside its slow-down distance."""
    cell.reset(0)
    h = 0.1
    times = np.empty(cycles)
    cpu = np.empty(cycles)
    classes: dict[str, int] = {}
    near_moving = []
    r_loops = [[s for s in ROBOT_LOOPS[i] if cell.robot_can_reach(i, s)] for i in range(cell.n_robots)]
    r_at, h_at = [0] * cell.n_robots, [0] * cell.n_humans
    robot_cmds = {i: RobotCommand(loop[0], 0.2) for i, loop in enumerate(r_loops)}
    human_cmds = {j: HumanCommand(HUMAN_LOOPS[j][0], 0.0, reach=False) for j in range(cell.n_humans)}
    for k in range(cycles):
        c0, t0 = time.process_time_ns(), time.perf_counter_ns()
        obs = cell.advance(h, robots=robot_cmds, humans=human_cmds)
        times[k] = (time.perf_counter_ns() - t0) / 1e3
        cpu[k] = (time.process_time_ns() - c0) / 1e3
        robot_cmds, human_cmds = {}, {}
        for i, r in enumerate(obs.robots):
            if r.done:
                r_at[i] += 1
                robot_cmds[i] = RobotCommand(r_loops[i][r_at[i] % len(r_loops[i])], 0.2)
        for j, hu in enumerate(obs.humans):
            if hu.done:
                h_at[j] += 1
                human_cmds[j] = HumanCommand(HUMAN_LOOPS[j][h_at[j] % 2], 0.0, reach=False)
        classes[obs.cycle_class] = classes.get(obs.cycle_class, 0) + 1
        near_moving.append(
            any(
                r.moving and obs.humans[r.closest_human].walking and r.min_distance < r.slowdown_distance
                for r in obs.robots
            )
        )
    return times, cpu, classes, np.asarray(near_moving)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3000)
    args = parser.parse_args()
    with Cell() as cell:
        run_cycles(cell, 200)  # warm the trajectory cache and the interpreter
        times, cpu, classes, full = run_cycles(cell, args.cycles)
        n = 2000
        t0 = time.perf_counter_ns()
        loop = ROBOT_LOOPS[0]
        for k in range(n):
            cell.plan_robot_task(loop[k % 3], 1.0, start=loop[(k + 1) % 3], robot=0)
        plan_us = (time.perf_counter_ns() - t0) / 1e3 / n
        fresh = Cell()
        t0 = time.perf_counter_ns()
        fresh.plan_robot_task("pick", 1.0, start="place", robot=0)
        plan_uncached_us = (time.perf_counter_ns() - t0) / 1e3
        fresh.close()
        substeps = cell.safety.substeps
    with Cell(load_scenario("cell_2x2")) as cell:
        run_cycles(cell, 200)
        times2, _, classes2, full2 = run_cycles(cell, args.cycles)
    sel = times[full] if full.any() else times
    sel2 = times2[full2] if full2.any() else times2
    print(f"{'measure':44s} {'value':>12s}")
    print(f"{'cycles timed':44s} {len(times):12d}")
    print(f"{'cycles, arm moving + human walking near':44s} {int(full.sum()):12d}")
    print(f"{'  median cycle, wall (us)':44s} {np.median(sel):12.1f}")
    print(f"{'  p99 cycle, wall (us)':44s} {np.percentile(sel, 99):12.1f}")
    cpu_sel = cpu[full] if full.any() else cpu
    print(f"{'  median cycle, process CPU (us)':44s} {np.median(cpu_sel):12.1f}")
    print(f"{'  p99 cycle, process CPU (us)':44s} {np.percentile(cpu_sel, 99):12.1f}")
    print(f"{'all cycles: median (us)':44s} {np.median(times):12.1f}")
    print(f"{'all cycles: p99 (us)':44s} {np.percentile(times, 99):12.1f}")
    print(f"{'plan cached task (us)':44s} {plan_us:12.2f}")
    print(f"{'plan uncached task (us)':44s} {plan_uncached_us:12.1f}")
    print(f"{'substeps per cycle':44s} {substeps:12d}")
    for name, count in sorted(classes.items()):
        print(f"{'class ' + name:44s} {count:12d}")
    print(f"{'2 robots x 2 humans: cycles near':44s} {int(full2.sum()):12d}")
    print(f"{'  median cycle, wall (us)':44s} {np.median(sel2):12.1f}")
    print(f"{'  p99 cycle, wall (us)':44s} {np.percentile(sel2, 99):12.1f}")
    for name, count in sorted(classes2.items()):
        print(f"{'  class ' + name:44s} {count:12d}")
    print(
        json.dumps(
            {
                "cycle_us": round(float(np.median(sel)), 1),
                "cycle_us_p99": round(float(np.percentile(sel, 99)), 1),
                "cycle_us_2x2": round(float(np.median(sel2)), 1),
                "plan_task_us": round(plan_us, 2),
                "substeps": substeps,
            }
        )
    )


if __name__ == "__main__":
    main()
