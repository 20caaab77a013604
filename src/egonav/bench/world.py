"""A simulator world for benchmarking: scene, free space, renderer and the map (collected once, cached on disk)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egonav.files import atomic_write
from egonav.sim.collect import collect_map, tour_frames
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene
from egonav.topomap import DescriptorSet, MapFormatError, TopoMap, load_topomap, save_topomap
from egonav.vpr.matching import describe_map

__all__ = ["MAP_SOURCES", "World", "load_world"]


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


MAP_SOURCES = {
    "collected": "the tour's frames built into the map directly",
    "ros1": "the tour recorded as a ROS 1 bag (rgb8, 16UC1 millimetres, nav_msgs/Odometry) and built from it",
    "sqlite3": "the tour recorded as a ROS 2 sqlite bag (rgb8, 32FC1 metres, TF map → odom → base_link)",
    "mcap": "the tour recorded as a ROS 2 MCAP bag (JPEG colour, compressedDepth PNG, TF) and built from it",
}
"""How a benchmark world's map is made from the mapping tour (``egonav bench --map-source``)."""


def _map_from_bag(scene: Scene, robot: RobotConfig, renderer: MujocoRenderer, storage: str) -> TopoMap:
    """The mapping tour written as a bag of ``storage`` (in a temporary folder) and the map built from it."""
    import tempfile

    from egonav.topomap.bags import build_map_from_bags, write_bag

    frames = tour_frames(scene, robot, renderer=renderer)
    tf = storage != "ros1"
    with tempfile.TemporaryDirectory(prefix="egonav-bag-") as folder:
        path = write_bag(Path(folder) / ("tour.bag" if storage == "ros1" else "tour"), frames, robot.camera(),
                         storage=storage, pose_source="tf" if tf else "odometry", compressed=storage == "mcap",
                         depth_encoding="32FC1" if storage == "sqlite3" else "16UC1")
        topomap, _ = build_map_from_bags([path], **({"pose_frame": "map", "base_frame": "base_link"} if tf else {}))
    return topomap


def load_world(family: str, seed: int, robot: RobotConfig, backend, cache_dir: Path | None, num_people: int = 0,
               map_source: str = "collected") -> World:
    """The world of (family, seed); its map is read from ``cache_dir/maps`` when present (made from the
    mapping tour as ``map_source`` says otherwise, then stored there) and its descriptors from
    ``cache_dir/descriptors``, one file per map and backend (so configurations with different backends share
    the cached maps without rewriting them)."""
    scene = generate_scene(family, seed)
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    renderer = MujocoRenderer(scene, robot, num_people=num_people)
    source = "" if map_source == "collected" else f"-{map_source}"
    map_dir = cache_dir / "maps" / f"{family}-{seed}-{robot.width_px}x{robot.height_px}{source}" if cache_dir else None
    topomap = None
    if map_dir is not None and map_dir.exists():
        try:
            topomap = load_topomap(map_dir)
        except MapFormatError:
            topomap = None
    if topomap is None:
        topomap = collect_map(scene, robot, renderer=renderer) if map_source == "collected" else \
            _map_from_bag(scene, robot, renderer, map_source)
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
