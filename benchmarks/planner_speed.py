"""Falco planner speed on one core: simulator depth views and the reference's synthetic depth scenes.

Usage: OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/planner_speed.py
Prints medians (and minima) of the per-cycle planning time, beside the reference C++ figures of
CMU's local planner measured on this kind of machine (depth scene: 22.6 ms at 10k, 82.7 ms at 50k points).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from timing import time_ms

from egonav.planner import PlannerConfig
from egonav.planner.falco import FalcoPlanner, obstacle_cloud
from egonav.planner.modulation import default_params

REFERENCE_CPP_MS = {10_000: 22.6, 50_000: 82.7}


def synthetic_depth_scene(n: int, rng: np.random.Generator) -> np.ndarray:
    """The reference's 'depth' scene: a forward ±45° view; a wall at 3.5 m, side walls at ±2 m, two boxes."""
    surfaces = []
    per = n // 4
    y = rng.uniform(-2.0, 2.0, per)
    surfaces.append(np.column_stack([np.full(per, 3.5), y]))
    for side in (-2.0, 2.0):
        x = rng.uniform(2.0, 3.5, per // 2)
        surfaces.append(np.column_stack([x, np.full(per // 2, side)]))
    for cx, cy in ((1.8, 0.9), (2.4, -1.0)):
        a = rng.uniform(0, 2 * np.pi, per // 2)
        surfaces.append(np.column_stack([cx + 0.2 * np.cos(a), cy + 0.2 * np.sin(a)]))
    xy = np.concatenate(surfaces)
    xy = xy[np.abs(np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))) <= 45.0]
    xy = xy[rng.integers(0, len(xy), n)]
    return np.column_stack([xy, rng.uniform(0.1, 0.9, n)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    cfg = PlannerConfig()
    params = default_params(cfg)
    planner = FalcoPlanner(cfg, 90.0)
    t = time.perf_counter()
    planner.lookup(params.scale)
    build_s = time.perf_counter() - t
    rows = []
    from egonav.sim.collect import collect_map
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import MujocoRenderer
    from egonav.sim.robot import RobotConfig

    robot = RobotConfig()
    scene = generate_scene("apartment", 0)
    renderer = MujocoRenderer(scene, robot)
    topomap = collect_map(scene, robot, renderer=renderer)
    views = [renderer.render(topomap.poses[k]) for k in np.linspace(0, topomap.num_nodes - 1, 30).astype(int)]
    camera, mount = robot.camera(), robot.mount()
    clouds = [obstacle_cloud(v.depth, camera, mount, cfg) for v in views]
    goal = np.array([1.5, 0.2])
    cloud_ms = time_ms(lambda: [obstacle_cloud(v.depth, camera, mount, cfg) for v in views], 5, 3)[0] / len(views)
    plan_times = []
    for cloud in clouds:
        plan_times.append(time_ms(lambda: planner.plan(cloud, goal, params), 5, 3)[0])
    rows.append(("simulator depth view 320×240 (apartment, 30 views)", f"{np.median([len(c) for c in clouds]):.0f} voxels",
                 f"{cloud_ms:.2f} ms cloud + {np.median(plan_times):.2f} ms plan", "≤ 2 ms", "–"))
    rng = np.random.default_rng(0)
    for n in (10_000, 50_000):
        raw = synthetic_depth_scene(n, rng)
        med, low = time_ms(lambda: planner.plan(raw, np.array([4.0, 0.0]), params), 30, 3)
        ref = REFERENCE_CPP_MS[n]
        rows.append(("synthetic depth scene, raw points", f"{n:,}", f"{med:.2f} ms (min {low:.2f})",
                     f"≤ {ref / 10:.2f} ms (10× faster)", f"{ref} ms ({ref / med:.0f}× ours)"))
    print(f"path library lookup built in {build_s:.2f} s (S = {params.scale}); per-cycle times, one core:\n")
    print("| input | points | ours (median) | target | reference C++ median |")
    print("|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
