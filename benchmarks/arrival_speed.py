"""Arrival registration speed on one core: the current view registered to the goal view of the arrival check.

Usage: OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/arrival_speed.py
Pairs of the simulator's own views (apartment 0): each of 30 map views as the goal view, registered from the
view recorded 1 m earlier along the tour (4 nodes back). Prints the median and the 90th percentile of the
whole check (both scans, ICP from its 12 starts, the see-through test) and the share of pairs accepted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from egonav.localization.arrival import GoalArrival
from egonav.localization.base import LocalizationConfig
from egonav.planner import PlannerConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    from egonav.sim.collect import collect_map
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import MujocoRenderer
    from egonav.sim.robot import RobotConfig

    robot = RobotConfig()
    scene = generate_scene("apartment", 0)
    renderer = MujocoRenderer(scene, robot)
    topomap = collect_map(scene, robot, renderer=renderer)
    planner = PlannerConfig()
    arrival = GoalArrival(LocalizationConfig(), robot.camera(), robot.mount(), min_height_m=planner.min_height_m,
                          max_height_m=planner.max_height_m, turn_rate_radps=1.0, control_period_s=0.2)
    goals = np.linspace(4, topomap.num_nodes - 1, 30).astype(int)
    pairs = [(renderer.render(topomap.poses[g]).depth, renderer.render(topomap.poses[g - 4]).depth, int(g))
             for g in goals]
    times, accepted = [], 0
    for goal_depth, depth, view in pairs:
        arrival.reset()  # the goal scan is computed inside the timed call, as on an arrival's first cycle
        start = time.perf_counter()
        accepted += arrival.register(depth, goal_depth, view) is not None
        times.append(1e3 * (time.perf_counter() - start))
    print("| pairs | median (ms) | 90th percentile (ms) | accepted |")
    print("|---|---|---|---|")
    print(f"| {len(pairs)} view pairs 1 m apart (apartment 0, 320×240) | {np.median(times):.1f} | "
          f"{np.percentile(times, 90):.1f} | {accepted} of {len(pairs)} |")


if __name__ == "__main__":
    main()
