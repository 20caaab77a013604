"""A simulator world for benchmarking: scene, free space, renderer and the map (collected once, cached on disk)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from egonav.sim.collect import collect_map
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene
from egonav.topomap import MapFormatError, TopoMap, load_topomap, save_descriptors, save_topomap
from egonav.vpr.matching import describe_map

__all__ = ["World", "load_world"]


@dataclass(eq=False)
class World:
    scene: Scene
    free: FreeSpace
    topomap: TopoMap
    renderer: MujocoRenderer


def load_world(family: str, seed: int, robot: RobotConfig, backend, cache_dir: Path | None, num_people: int = 0) -> World:
    """The world of (family, seed); its map is read from ``cache_dir/maps`` when present (collected and
    described with ``backend`` otherwise, then stored there)."""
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
    if topomap.descriptors is None or topomap.descriptors.backend != backend.name:
        topomap = topomap.with_descriptors(describe_map(topomap, backend))
        if map_dir is not None:
            save_descriptors(map_dir, topomap.descriptors)
    return World(scene, free, topomap, renderer)
