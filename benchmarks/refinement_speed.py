"""Perception and refinement speed on simulator views (320×240 RGB-D, this machine).

Usage: MUJOCO_GL=egl python benchmarks/refinement_speed.py [--views 40]
Prints medians of the default segmentation and of grid + distance transform + skeleton + candidates +
scoring, beside the paper's Jetson Orin NX figures (100 ms preprocessing, 40 ms refinement).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from egonav.geometry import Pose2D
from egonav.perception import PerceptionConfig
from egonav.perception.birdseye import birdseye_grid
from egonav.perception.ground_plane import GroundPlaneSegmenter
from egonav.refinement import RefinementConfig, refine_waypoint
from egonav.sim.collect import collect_map
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=40)
    args = parser.parse_args()
    robot = RobotConfig()
    scene = generate_scene("apartment", 0)
    renderer = MujocoRenderer(scene, robot)
    topomap = collect_map(scene, robot, renderer=renderer)
    nodes = np.linspace(0, topomap.num_nodes - 6, args.views).astype(int)
    cfg, rcfg = PerceptionConfig(), RefinementConfig()
    segmenter = GroundPlaneSegmenter(robot.camera(), robot.mount(), cfg)
    seg_ms, refine_ms, grid_ms = [], [], []
    for node in nodes:
        view = renderer.render(topomap.poses[node])
        t0 = time.perf_counter()
        seg = segmenter.segment(view.rgb, view.depth)
        t1 = time.perf_counter()
        grid = birdseye_grid(seg, view.depth, robot.camera(), robot.mount(), cfg)
        t2 = time.perf_counter()
        refine_waypoint(np.array([1.0, 0.0, 0.0]), seg, view.depth, grid, Pose2D.from_array(topomap.poses[node]),
                        Pose2D.from_array(topomap.poses[node + 4]), rcfg)
        t3 = time.perf_counter()
        seg_ms.append(1e3 * (t1 - t0))
        grid_ms.append(1e3 * (t2 - t1))
        refine_ms.append(1e3 * (t3 - t1))
    print("| stage | median (this machine, 320×240) | target | paper (Jetson Orin NX) |")
    print("|---|---|---|---|")
    print(f"| segmentation (depth ground plane) | {np.median(seg_ms):.2f} ms | ≤ 5 ms | 100 ms (DFormerv2 preprocessing) |")
    print(f"| grid + distance transform + skeleton + candidates + scoring | {np.median(refine_ms):.2f} ms "
          f"(grid alone {np.median(grid_ms):.2f} ms) | ≤ 5 ms | 40 ms (refinement) |")


if __name__ == "__main__":
    main()
