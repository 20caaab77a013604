"""Training data for place recognition: views around the mapping tours, places as folders.

Layout (GSV-Cities-like: a place is a folder of several images of it)::

    DIR/dataset.yaml                      name, image size, places, images, the sampling ranges
    DIR/<family><seed>/images.csv         one row per image: place, image, x, y, yaw, room, offsets, lighting, people
    DIR/<family><seed>/<place>/<k>.jpg    320×240 RGB; k = 0 is the place's pose on the tour, as a map records it

Places lie every ``place_spacing_m`` along a scene's mapping tour (the one ``collect_map`` drives, so
every place is seen in both directions). Image 0 of a place is taken from the tour pose under the default
lighting; the others are displaced sideways by up to ±0.5 m (less where the robot would not fit), along
the tour by up to ±0.15 m and turned by up to ±30°, under a lighting drawn between the default and the
shifted one (a random mix, intensities jittered by ±15 %), and with probability 0.3 one or two people
stand 1–4 m ahead in view. Poses are world metres and radians; ``room`` is the index of the room
rectangle holding the position (−1: none). Which images show the same place is for the trainer to
decide from the poses (``egonav.vpr.training``), so a place passed twice shares positives across folders.

Scenes use the training seeds (``DATASET_SEED_BASE`` on, disjoint from the benchmark's evaluation and
tuning scenes and from the held-out ``HELDOUT_SEED_BASE`` scenes that ``egonav evaluate vpr`` uses by
default). A scene is written into a temporary folder renamed when complete: an interrupted export
resumes with the next missing scene and never leaves a partial one.
"""

from __future__ import annotations

import csv
import dataclasses
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from egonav.files import atomic_write
from egonav.sim.collect import CollectionConfig, tour_path, tour_poses
from egonav.sim.dataset import DATASET_SEED_BASE, HELDOUT_SEED_BASE
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import FAMILIES, generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene

__all__ = ["CSV_COLUMNS", "VprSampling", "export_vpr_dataset", "room_of", "sample_views"]

CSV_COLUMNS = ("place", "image", "x", "y", "yaw", "room", "lateral_m", "yaw_offset_deg", "lighting_mix", "people")


@dataclasses.dataclass(frozen=True)
class VprSampling:
    """How the views of one place are drawn (metres, degrees)."""

    place_spacing_m: float = 1.0
    images_per_place: int = 4
    max_lateral_m: float = 0.5
    max_along_m: float = 0.15
    max_yaw_deg: float = 30.0
    people_probability: float = 0.3
    people_distance_m: tuple[float, float] = (1.0, 4.0)


def room_of(scene: Scene, xy: np.ndarray) -> np.ndarray:
    """(N,) index of the first room rectangle holding each position (N, 2), −1 where none does."""
    xy = np.atleast_2d(xy)
    r = np.asarray(scene.rooms, dtype=float).reshape(-1, 4)
    inside = ((xy[:, None, 0] >= r[None, :, 0]) & (xy[:, None, 0] <= r[None, :, 2])
              & (xy[:, None, 1] >= r[None, :, 1]) & (xy[:, None, 1] <= r[None, :, 3]))
    return np.where(inside.any(axis=1), inside.argmax(axis=1), -1)


def sample_views(tour: np.ndarray, free: FreeSpace, rng: np.random.Generator,
                 sampling: VprSampling = VprSampling()) -> list[dict]:
    """One row per image (without ``room`` and ``people``): the place index, the image index, the pose and
    how it was displaced. ``tour``: (N, 3) tour poses; a place every ``place_spacing_m`` of its arc."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tour[:, :2], axis=0), axis=1))])
    centres = np.searchsorted(arc, np.arange(0.0, arc[-1] + 1e-9, sampling.place_spacing_m))
    rows = []
    for place, i in enumerate(np.minimum(centres, len(tour) - 1)):
        x, y, yaw = tour[i]
        forward, left = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
        for k in range(sampling.images_per_place):
            lateral = along = turn = mix = 0.0
            if k > 0:
                lateral = rng.uniform(-sampling.max_lateral_m, sampling.max_lateral_m)
                along = rng.uniform(-sampling.max_along_m, sampling.max_along_m)
                turn = rng.uniform(-sampling.max_yaw_deg, sampling.max_yaw_deg)
                mix = rng.uniform(0.0, 1.0)
                for _ in range(6):  # halve the displacement until the robot fits there
                    if free.is_free(np.array([x, y]) + along * forward + lateral * left):
                        break
                    lateral, along = lateral / 2, along / 2
                else:
                    lateral = along = 0.0
            p = np.array([x, y]) + along * forward + lateral * left
            rows.append({"place": place, "image": k, "x": float(p[0]), "y": float(p[1]),
                         "yaw": float(yaw + np.radians(turn)), "lateral_m": float(lateral),
                         "yaw_offset_deg": float(turn), "lighting_mix": float(mix)})
    return rows


def _mixed_lighting(mix: float, rng: np.random.Generator) -> Lighting:
    """A lighting ``mix`` of the way from the default to the shifted one, intensities jittered ±15 %."""
    def between(a, b):
        mixed = np.asarray(a) * (1 - mix) + np.asarray(b) * mix
        return tuple(mixed.tolist()) if isinstance(a, tuple) else float(mixed)

    default, shifted = Lighting(), Lighting.shifted()
    blend = {f.name: between(getattr(default, f.name), getattr(shifted, f.name)) for f in dataclasses.fields(Lighting)}
    for key in ("intensity", "ambient", "lamp_intensity"):
        blend[key] *= rng.uniform(0.85, 1.15)
    return Lighting(**blend)


def _people_ahead(pose: np.ndarray, free: FreeSpace, rng: np.random.Generator, sampling: VprSampling) -> np.ndarray:
    """(2, 2) positions of up to two people standing in view ahead of ``pose`` (NaN rows: nobody)."""
    out = np.full((2, 2), np.nan)
    if rng.random() >= sampling.people_probability:
        return out
    for j in range(int(rng.integers(1, 3))):
        for _ in range(10):
            r, bearing = rng.uniform(*sampling.people_distance_m), pose[2] + rng.uniform(-0.6, 0.6)
            p = pose[:2] + r * np.array([np.cos(bearing), np.sin(bearing)])
            if free.is_free(p):
                out[j] = p
                break
    return out


def export_vpr_dataset(out_dir: Path, num_scenes: int, *, seed: int = 0, held_out: bool = False,
                       sampling: VprSampling = VprSampling(),
                       progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write the views of ``num_scenes`` scenes (families in turn); return their folders (resumable).

    Scene ``k`` has seed ``DATASET_SEED_BASE + k`` (``HELDOUT_SEED_BASE + k`` with ``held_out``); ``seed``
    varies the tour order and the views only."""
    if num_scenes > HELDOUT_SEED_BASE - DATASET_SEED_BASE:
        raise ValueError(f"at most {HELDOUT_SEED_BASE - DATASET_SEED_BASE} training scenes; got {num_scenes}")
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig()
    families = list(FAMILIES)
    base = HELDOUT_SEED_BASE if held_out else DATASET_SEED_BASE
    written, places, images = [], 0, 0
    for k in range(num_scenes):
        family, scene_seed = families[k % len(families)], base + k
        folder = out_dir / f"{family}{scene_seed}"
        if not (folder / "images.csv").is_file():
            _write_scene(folder, generate_scene(family, scene_seed), robot, np.random.default_rng([seed, k]), sampling)
            if progress:
                progress(folder.name)
        with open(folder / "images.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        places += len({r["place"] for r in rows})
        images += len(rows)
        written.append(folder)
    info = {"name": "egonav_vpr", "image_size": [robot.width_px, robot.height_px], "scenes": len(written),
            "places": places, "images": images, "seed": seed, "held_out": held_out,
            "sampling": {f.name: getattr(sampling, f.name) if not isinstance(getattr(sampling, f.name), tuple)
                         else list(getattr(sampling, f.name)) for f in dataclasses.fields(VprSampling)}}
    with atomic_write(out_dir / "dataset.yaml", "w") as f:
        f.write(yaml.safe_dump(info, sort_keys=False))
    return written


def _write_scene(folder: Path, scene: Scene, robot: RobotConfig, rng: np.random.Generator,
                 sampling: VprSampling) -> None:
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    tour = tour_poses(tour_path(scene, free, rng), CollectionConfig())
    rows = sample_views(tour, free, rng, sampling)
    staging = folder.parent / f".{folder.name}.writing"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    renderer = MujocoRenderer(scene, robot, num_people=2)
    try:
        for row in rows:
            pose = np.array([row["x"], row["y"], row["yaw"]])
            renderer.set_lighting(Lighting() if row["image"] == 0 else _mixed_lighting(row["lighting_mix"], rng))
            people = np.full((2, 2), np.nan) if row["image"] == 0 else _people_ahead(pose, free, rng, sampling)
            renderer.set_people(people)
            row["people"] = int(np.isfinite(people[:, 0]).sum())
            row["room"] = int(room_of(scene, pose[:2])[0])
            place_dir = staging / f"{row['place']:04d}"
            place_dir.mkdir(exist_ok=True)
            Image.fromarray(renderer.render(pose, labels=False).rgb).save(place_dir / f"{row['image']}.jpg", quality=92)
    finally:
        renderer.close()
    with open(staging / "images.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    shutil.rmtree(folder, ignore_errors=True)
    staging.rename(folder)
