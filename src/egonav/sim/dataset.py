"""Training data for waypoint predictors: simulator drives in the layout GNM/ViNT training code reads.

Each trajectory is a folder ``<scene>_<k>/`` of numbered frames ``0.jpg, 1.jpg, …`` (160×120 RGB, 4 Hz,
the official training rate) and ``traj_data.pkl``, a pickled dict with ``position`` (T, 2) and ``yaw``
(T,) float64 world poses (m, rad). A drive follows a scene's tour with realistic variation: the speed
changes every few seconds (0.2–0.6 m/s), the robot wanders up to 0.3 m off the centre line, every 8–20 s
it veers up to 0.7 m off the route and recovers, and the lighting is the default or the shifted one.
Scenes use seeds from 1000 on, disjoint from the benchmark's evaluation (0–3) and tuning (100) scenes
and from the predictor evaluation's held-out scenes (``HELDOUT_SEED_BASE``, 5000 on). ``dataset.yaml``
records the metric waypoint spacing (mean distance between frames) that the official data configuration
asks for.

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

__all__ = ["DATASET_SEED_BASE", "FRAME_RATE_HZ", "HELDOUT_SEED_BASE", "drive", "export_dataset"]

DATASET_SEED_BASE = 1000
HELDOUT_SEED_BASE = 5000
FRAME_RATE_HZ = 4.0
IMAGE_SIZE = (160, 120)
_MAX_OFFSET_M = 0.3
_RECOVERY_OFFSET_M = (0.35, 0.7)
_RECOVERY_EVERY_S = (8.0, 20.0)


def drive(path: np.ndarray, free: FreeSpace, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) poses at 4 Hz along a dense path.

    Variation: the speed changes every 2–6 s (0.2–0.6 m/s) and the robot wanders up to 0.3 m off the
    centre line. Every 8–20 s a recovery manoeuvre happens: the robot veers off quickly (0.12 m per
    frame) to 0.35–0.7 m beside the path and steers back slowly (0.04 m per frame), so that most frames
    of the manoeuvre show a robot off the route turning back onto it. Offsets that would leave free space
    are cut short. The heading is the direction of the robot's own motion (a diff-drive robot does not
    slide sideways), smoothed over the next 0.3 m.
    """
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s, points = 0.0, []
    speed, next_change = rng.uniform(0.2, 0.6), 0.0
    offset, offset_target, rate = 0.0, 0.0, 0.03
    next_recovery = rng.uniform(*_RECOVERY_EVERY_S)
    while s < arc[-1]:
        t = len(points) / FRAME_RATE_HZ
        if t >= next_recovery:
            offset_target = rng.choice([-1.0, 1.0]) * rng.uniform(*_RECOVERY_OFFSET_M)
            rate, next_recovery = 0.12, t + rng.uniform(*_RECOVERY_EVERY_S)
        elif t >= next_change:
            speed, next_change = rng.uniform(0.2, 0.6), t + rng.uniform(2.0, 6.0)
            offset_target, rate = rng.uniform(-_MAX_OFFSET_M, _MAX_OFFSET_M), 0.03
        offset += np.clip(offset_target - offset, -rate, rate)
        if rate > 0.1 and abs(offset - offset_target) < 1e-9:  # reached the side: steer back slowly
            offset_target, rate = 0.0, 0.04
        x, y = np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])
        ahead = min(s + 0.05, arc[-1])
        dx, dy = np.interp(ahead, arc, path[:, 0]) - x, np.interp(ahead, arc, path[:, 1]) - y
        direction = np.arctan2(dy, dx) if np.hypot(dx, dy) > 1e-9 else 0.0
        point = np.array([x - np.sin(direction) * offset, y + np.cos(direction) * offset])
        if not free.is_free(point):
            offset, offset_target, rate = 0.0, 0.0, 0.03
            point = np.array([x, y])
        points.append(point)
        s += speed / FRAME_RATE_HZ
    points = np.array(points)
    return np.column_stack([points, _motion_heading(points, 0.3) + rng.normal(0.0, 0.03, len(points))])


def _motion_heading(points: np.ndarray, lookahead_m: float) -> np.ndarray:
    """(T,) heading (rad) from each point towards the first later point ``lookahead_m`` away (the last
    heading is kept at the end of the drive)."""
    heading = np.zeros(len(points))
    for i in range(len(points)):
        far = np.nonzero(np.linalg.norm(points[i + 1:] - points[i], axis=1) >= lookahead_m)[0]
        if len(far):
            d = points[i + 1 + far[0]] - points[i]
            heading[i] = np.arctan2(d[1], d[0])
        else:
            heading[i] = heading[i - 1] if i else 0.0
    return heading


def export_dataset(out_dir: Path, num_scenes: int, *, trajectories_per_scene: int = 2, seed: int = 0,
                   held_out: bool = False, progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write ``num_scenes × trajectories_per_scene`` trajectories (families in turn); return their folders.

    Scene ``k`` has seed ``DATASET_SEED_BASE + k`` (training) or ``HELDOUT_SEED_BASE + k`` (``held_out``,
    for evaluation); ``seed`` varies only the drives.
    """
    if num_scenes > HELDOUT_SEED_BASE - DATASET_SEED_BASE:
        raise ValueError(f"at most {HELDOUT_SEED_BASE - DATASET_SEED_BASE} training scenes (seeds "
                         f"{DATASET_SEED_BASE}…{HELDOUT_SEED_BASE - 1}); got {num_scenes}")
    base = HELDOUT_SEED_BASE if held_out else DATASET_SEED_BASE
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    families = list(FAMILIES)
    written, spacings = [], []
    for k in range(num_scenes):
        family, scene_seed = families[k % len(families)], base + k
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
