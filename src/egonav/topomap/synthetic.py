"""Synthetic recordings in the user-facing format (image folder + poses CSV), for examples and tests.

The images are procedural: each pose gets a pattern that depends smoothly on position and heading, so
nearby poses look alike and distant ones differ. The depth is a constant wall at ``wall_distance_m``.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

__all__ = ["polyline_poses", "write_recording"]


def polyline_poses(corners: Sequence[tuple[float, float]], step_m: float) -> np.ndarray:
    """(N, 3) poses every ``step_m`` along a polyline of (x, y) corners, yaw along the direction of travel."""
    corners_arr = np.asarray(corners, dtype=float)
    poses = []
    for a, b in zip(corners_arr[:-1], corners_arr[1:]):
        length = float(np.linalg.norm(b - a))
        yaw = float(np.arctan2(*(b - a)[::-1]))
        for s in np.arange(0.0, length, step_m):
            poses.append((*(a + (b - a) * s / length), yaw))
    poses.append((*corners_arr[-1], poses[-1][2] if poses else 0.0))
    return np.array(poses)


def _image(pose: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    h, w = size
    v, u = np.mgrid[0:h, 0:w].astype(float)
    x, y, yaw = pose
    channels = [np.sin(u / w * (3 + k) + x * (1.3 + k) + np.cos(yaw) * 2) * np.cos(v / h * (2 + k) + y * (0.9 + k))
                for k in range(3)]
    return np.clip(127.5 + 120 * np.stack(channels, axis=-1), 0, 255).astype(np.uint8)


def write_recording(
    folder: Path,
    sequences: Sequence[np.ndarray],
    *,
    image_size: tuple[int, int] = (48, 64),
    wall_distance_m: float = 3.0,
    with_depth: bool = True,
    frame_period_s: float = 0.1,
) -> tuple[Path, Path, Path | None]:
    """Write ``images/``, optional ``depth/`` (16-bit mm PNG) and ``poses.csv`` under ``folder``.

    Returns:
        (images_dir, poses_csv, depth_dir or None)
    """
    images = folder / "images"
    depth_dir = folder / "depth" if with_depth else None
    images.mkdir(parents=True, exist_ok=True)
    if depth_dir is not None:
        depth_dir.mkdir(exist_ok=True)
    csv_path = folder / "poses.csv"
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["image", "timestamp", "x", "y", "yaw", "sequence"])
        for s, poses in enumerate(sequences):
            for i, pose in enumerate(poses):
                name = f"s{s}_{i:05d}.png"
                Image.fromarray(_image(pose, image_size)).save(images / name)
                if depth_dir is not None:
                    mm = np.full(image_size, round(wall_distance_m * 1000), dtype=np.uint16)
                    Image.fromarray(mm).save(depth_dir / name)
                writer.writerow([name, f"{i * frame_period_s:.3f}", *(repr(float(v)) for v in pose), s])
    return images, csv_path, depth_dir
