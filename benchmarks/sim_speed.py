"""Simulator speed on this machine: frame rendering, collision queries, a full env step, map collection.

Usage: MUJOCO_GL=egl python benchmarks/sim_speed.py [--frames 60]
Prints a Markdown table of medians against the targets of the simulator's specification.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from timing import median_ms_over

from egonav.observation import Command
from egonav.sim.collect import CollectionConfig, collect_map, tour_path, tour_poses
from egonav.sim.env import NavigationEnv
from egonav.sim.episodes import Episode
from egonav.sim.freespace import FreeSpace, disk_hits_boxes
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    scene = generate_scene("apartment", 0)
    robot = RobotConfig()
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    poses = tour_poses(tour_path(scene, free, np.random.default_rng(0)), CollectionConfig())
    poses = poses[np.linspace(0, len(poses) - 1, args.frames).astype(int)]
    rows = []
    for width, height, target in ((320, 240, 10.0), (640, 480, 25.0)):
        renderer = MujocoRenderer(scene, RobotConfig(width_px=width, height_px=height))
        renderer.render(poses[0])
        rows.append((f"RGB + depth + labels {width}×{height}", f"{median_ms_over(renderer.render, poses):.2f} ms",
                     f"≤ {target:g} ms"))
        renderer.close()
    boxes = scene.footprints(0.02, robot.height_m)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = scene.bounds
    queries = rng.uniform([x0, y0], [x1, y1], (2000, 2))
    query_us = median_ms_over(lambda p: disk_hits_boxes(p[None], robot.radius_m, *boxes), queries) * 1000.0
    rows.append((f"collision query (exact disk vs {len(boxes[0])} boxes)", f"{query_us:.1f} µs", "≤ 50 µs"))
    episode = Episode("medium", 0, "apartment", 0, 0, 1, tuple(poses[0]), tuple(poses[-1][:2]), 10.0, 10.0)
    env = NavigationEnv(scene, episode, robot, free=free)
    commands = [Command(0.3, float(w)) for w in rng.uniform(-0.5, 0.5, args.frames)]
    env.step(commands[0])
    rows.append(("env step at 5 Hz, 10 sub-steps, 320×240", f"{median_ms_over(env.step, commands):.2f} ms", "≤ 15 ms"))
    env.renderer.close()
    t = time.perf_counter()
    topomap = collect_map(scene, robot)
    collect_s = time.perf_counter() - t
    rows.append((f"map collection, apartment seed 0 ({topomap.num_nodes} nodes)",
                 f"{collect_s:.2f} s ({1000 * collect_s / topomap.num_nodes:.1f} ms per node)",
                 "≤ 30 s for ≥ 300 nodes"))
    print("| measurement | median | target |")
    print("|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
