"""Training data for waypoint predictors: simulator drives in the layout GNM/ViNT training code reads.

Each trajectory is a folder ``<scene>_<k>/`` of numbered frames ``0.jpg, 1.jpg, …`` (160×120 RGB, 4 Hz,
the official training rate) and ``traj_data.pkl``, a pickled dict with ``position`` (T, 2) and ``yaw``
(T,) float64 world poses (m, rad). A drive follows a scene's tour with realistic variation: the speed
changes every few seconds (0.2–0.6 m/s), the robot wanders up to 0.3 m off the centre line and comes back,
and the lighting is the default or the shifted one. Scenes use seeds from 1000 on, disjoint from the
benchmark's evaluation (0–3) and tuning (100) scenes. ``dataset.yaml`` records the metric waypoint
spacing (mean distance between frames) that the official data configuration asks for.

A trajectory is written into a temporary folder and renamed when complete, so an interrupted export
resumes where it stopped and never leaves a partial trajectory.
"""

from __future__ import annotations

import pickle
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from egonav.sim.collect import tour_path
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import FAMILIES, generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig

__all__ = ["DATASET_SEED_BASE", "FRAME_RATE_HZ", "drive", "export_dataset"]

DATASET_SEED_BASE = 1000
FRAME_RATE_HZ = 4.0
IMAGE_SIZE = (160, 120)
_MAX_OFFSET_M = 0.3


def drive(path: np.ndarray, free: FreeSpace, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) poses at 4 Hz along a dense path, with speed changes and a wandering lateral offset that
    stays in free space; the heading follows the direction of travel."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s, poses = 0.0, []
    speed, next_change = rng.uniform(0.2, 0.6), 0.0
    offset, offset_target = 0.0, 0.0
    while s < arc[-1]:
        t = len(poses) / FRAME_RATE_HZ
        if t >= next_change:
            speed, next_change = rng.uniform(0.2, 0.6), t + rng.uniform(2.0, 6.0)
            offset_target = rng.uniform(-_MAX_OFFSET_M, _MAX_OFFSET_M)
        offset += np.clip(offset_target - offset, -0.03, 0.03)
        x, y = np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])
        ahead = min(s + 0.3, arc[-1])
        dx, dy = np.interp(ahead, arc, path[:, 0]) - x, np.interp(ahead, arc, path[:, 1]) - y
        heading = np.arctan2(dy, dx) if np.hypot(dx, dy) > 1e-6 else (poses[-1][2] if poses else 0.0)
        point = np.array([x - np.sin(heading) * offset, y + np.cos(heading) * offset])
        if not free.is_free(point):
            offset, offset_target = 0.0, 0.0
            point = np.array([x, y])
        poses.append((point[0], point[1], heading + rng.normal(0.0, 0.03)))
        s += speed / FRAME_RATE_HZ
    return np.array(poses)


def export_dataset(out_dir: Path, num_scenes: int, *, trajectories_per_scene: int = 2, seed: int = 0,
                   progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write ``num_scenes × trajectories_per_scene`` trajectories (families in turn); return their folders."""
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    families = list(FAMILIES)
    written, spacings = [], []
    for k in range(num_scenes):
        family, scene_seed = families[k % len(families)], DATASET_SEED_BASE + seed * 1000 + k
        scene = generate_scene(family, scene_seed)
        free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
        renderer = None
        for j in range(trajectories_per_scene):
            folder = out_dir / f"{family}{scene_seed}_{j}"
            rng = np.random.default_rng([seed, k, j])
            poses = drive(tour_path(scene, free, rng), free, rng)
            spacings.append(float(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1).mean()))
            if folder.exists():
                written.append(folder)
                continue
            renderer = renderer or MujocoRenderer(scene, robot)
            renderer.set_lighting(Lighting.shifted() if rng.random() < 0.3 else Lighting())
            staging = out_dir / f".{folder.name}.writing"
            shutil.rmtree(staging, ignore_errors=True)
            staging.mkdir()
            for i, pose in enumerate(poses):
                Image.fromarray(renderer.render(pose).rgb).save(staging / f"{i}.jpg", quality=95)
            with open(staging / "traj_data.pkl", "wb") as f:
                pickle.dump({"position": poses[:, :2].astype(np.float64), "yaw": poses[:, 2].astype(np.float64)}, f)
            staging.rename(folder)
            written.append(folder)
            if progress:
                progress(f"{folder.name}: {len(poses)} frames")
        if renderer is not None:
            renderer.close()
    info = {"name": "egonav_sim", "metric_waypoint_spacing": round(float(np.mean(spacings)), 4),
            "frame_rate_hz": FRAME_RATE_HZ, "image_size": list(IMAGE_SIZE), "trajectories": len(written)}
    (out_dir / "dataset.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
    return written
