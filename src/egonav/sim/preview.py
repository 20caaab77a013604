"""A scene at a glance: top-down plan with the mapping tour and map nodes, and camera views along the tour.

The views form a recording that ``egonav map build`` reads: ``poses.csv`` (image, timestamp, x, y, yaw,
depth, sequence; each view a sequence of its own) beside the RGB PNGs and 16-bit millimetre depth PNGs; ``*_depth_shaded.png`` and ``*_labels.png``
are for looking at.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from PIL import Image

from egonav.files import atomic_write
from egonav.sim.collect import CollectionConfig, collect_map, tour_path, tour_poses
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.topomap.io import write_depth_png

__all__ = ["write_preview"]


def write_preview(family: str, seed: int, out_dir: Path, views: int = 3) -> str:
    """Write ``topdown.png`` and ``views`` camera views (RGB, depth, labels PNGs) of scene (family, seed) to
    ``out_dir``; return a one-line summary."""
    from egonav.viz.topdown import depth_image, label_image, save_topdown

    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig()
    scene = generate_scene(family, seed)
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    renderer = MujocoRenderer(scene, robot)
    config = CollectionConfig()
    tour = tour_path(scene, free, np.random.default_rng(config.seed))
    topomap = collect_map(scene, robot, config, renderer=renderer)
    save_topdown(out_dir / "topdown.png", scene, free, tour=tour, topomap=topomap)
    poses = tour_poses(tour, config)
    rows = []
    for k, i in enumerate(np.linspace(0, len(poses) - 1, views + 2)[1:-1].astype(int)):
        view = renderer.render(poses[i])
        Image.fromarray(view.rgb).save(out_dir / f"view{k}_rgb.png")
        write_depth_png(out_dir / f"view{k}_depth.png", view.depth)
        Image.fromarray(depth_image(view.depth, robot.max_depth_m)).save(out_dir / f"view{k}_depth_shaded.png")
        Image.fromarray(label_image(view.labels)).save(out_dir / f"view{k}_labels.png")
        x, y, yaw = poses[i]
        rows.append([f"view{k}_rgb.png", f"{float(i):.1f}", repr(float(x)), repr(float(y)), repr(float(yaw)),
                     f"view{k}_depth.png", k])  # each view its own sequence: snapshots, not one drive
    renderer.close()
    with atomic_write(out_dir / "poses.csv", "w") as f:
        writer = csv.writer(f)
        writer.writerow(["image", "timestamp", "x", "y", "yaw", "depth", "sequence"])
        writer.writerows(rows)
    return (f"wrote {out_dir}: topdown.png, {views} views and poses.csv (a recording for `egonav map build`); "
            f"{len(scene.boxes)} boxes, {topomap.num_nodes} map nodes")
