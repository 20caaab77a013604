"""A simulator world for benchmarking: scene, free space, renderer and the map (collected once, cached on disk)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egonav.files import atomic_write
from egonav.sim.collect import collect_map
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene
from egonav.topomap import DescriptorSet, MapFormatError, TopoMap, load_topomap, save_topomap
from egonav.vpr.matching import describe_map

__all__ = ["World", "load_world"]


@dataclass(eq=False)
class World:
    scene: Scene
    free: FreeSpace
    topomap: TopoMap
    renderer: MujocoRenderer
    map_dir: Path | None = None

    def use_descriptors(self, backend) -> None:
        """Give the map the descriptors of ``backend`` (from the cache when it holds them)."""
        if self.topomap.descriptors is None or self.topomap.descriptors.backend != backend.name:
            self.topomap = self.topomap.with_descriptors(_descriptors(self.topomap, backend, self.map_dir))


def load_world(family: str, seed: int, robot: RobotConfig, backend, cache_dir: Path | None, num_people: int = 0) -> World:
    """The world of (family, seed); its map is read from ``cache_dir/maps`` when present (collected
    otherwise, then stored there) and its descriptors from ``cache_dir/descriptors``, one file per map and
    backend (so configurations with different backends share the cached maps without rewriting them)."""
    scene = generate_scene(family, seed)
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    renderer = MujocoRenderer(scene, robot, num_people=num_people)
    map_dir = cache_dir / "maps" / f"{family}-{seed}-{robot.width_px}x{robot.height_px}" if cache_dir else None
    topomap = None
    if map_dir is not None and map_dir.exists():
        try:
            topomap = load_topomap(map_dir)
        except MapFormatError:
            topomap = None
    if topomap is None:
        topomap = collect_map(scene, robot, renderer=renderer)
        if map_dir is not None:
            save_topomap(topomap, map_dir)
    world = World(scene, free, topomap, renderer, map_dir)
    world.use_descriptors(backend)
    return world


def _descriptors(topomap: TopoMap, backend, map_dir: Path | None) -> DescriptorSet:
    """The map's descriptors of ``backend``: read from the cache when it holds them, computed (and cached) otherwise."""
    path = map_dir.parent.parent / "descriptors" / f"{map_dir.name}-{backend.name}.npy" if map_dir else None
    if path is not None and path.is_file():
        vectors = np.load(path, allow_pickle=False)
        if vectors.shape == (len(topomap.views), backend.dim):
            return DescriptorSet(backend.name, vectors)
    descriptors = describe_map(topomap, backend)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(path) as f:
            np.save(f, descriptors.vectors, allow_pickle=False)
    return descriptors
