"""Map collection: a tour through the scene's rooms, recorded every node spacing into a TopoMap.

The tour visits every room (greedily, nearest next) along free-space shortest paths that keep to the
middle of passages, then drives back the same way to the first room, so every place is recorded in both
directions; where the tour passes a place twice (leaving a room the way it came, crossing its own
route) the frames merge and the map becomes a graph rather than a chain. An open room is toured as a
loop through its four quadrants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egonav.params import StageConfig, param
from egonav.sim.freespace import FreeSpace
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene
from egonav.topomap import Frame, MapBuildConfig, TopoMap, build_topomap

__all__ = ["CollectionConfig", "collect_map", "resample_path", "tour_frames", "tour_path", "tour_poses"]


@dataclass(frozen=True)
class CollectionConfig(StageConfig):
    """How the mapping drive is made and recorded."""

    node_spacing_m: float = param(0.25, doc="distance between recorded frames", unit="m",
                                  source="paper Table III (node spacing)", lo=0.05, hi=5.0)
    heading_smoothing_m: float = param(0.6, doc="the camera heading follows the path direction averaged over this length",
                                       unit="m", source="our choice", lo=0.0, hi=5.0)
    pose_noise_m: float = param(0.0, doc="standard deviation of noise added to the recorded positions", unit="m",
                                source="our choice (0: ground-truth poses)", lo=0.0, hi=1.0)
    pose_noise_rad: float = param(0.0, doc="standard deviation of noise added to the recorded headings", unit="rad",
                                  source="our choice", lo=0.0, hi=1.0)
    seed: int = param(0, doc="seed of the tour order and the pose noise", source="user", lo=0, hi=2**31 - 1)


def _room_anchor(free: FreeSpace, room: np.ndarray) -> np.ndarray:
    """The free cell nearest a room's centre with the largest clearance nearby."""
    x0, y0, x1, y1 = room
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    cells = np.argwhere(free.free)
    xy = free.grid.centre_of(cells)
    inside = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
    if not inside.any():
        raise ValueError(f"room {np.round(room, 2).tolist()} has no free space for the robot")
    xy, cells = xy[inside], cells[inside]
    score = np.linalg.norm(xy - centre, axis=1) - 2.0 * free.clearance_m[cells[:, 0], cells[:, 1]]
    return xy[int(np.argmin(score))]


def tour_path(scene: Scene, free: FreeSpace, rng: np.random.Generator) -> np.ndarray:
    """(K, 2) dense path (cell centres) of the mapping tour."""
    anchors = [_room_anchor(free, room) for room in scene.rooms]
    if len(anchors) == 1:  # one open room: a loop through its four quadrants
        x0, y0, x1, y1 = scene.rooms[0]
        quads = [(x0, y0, (x0 + x1) / 2, (y0 + y1) / 2), ((x0 + x1) / 2, y0, x1, (y0 + y1) / 2),
                 ((x0 + x1) / 2, (y0 + y1) / 2, x1, y1), (x0, (y0 + y1) / 2, (x0 + x1) / 2, y1)]
        anchors = [_room_anchor(free, np.array(q)) for q in quads]
        order = anchors + anchors[:1]
    else:
        # visit every room greedily by geodesic distance, then come back to the start
        start = int(rng.integers(len(anchors)))
        remaining = [i for i in range(len(anchors)) if i != start]
        order_idx = [start]
        while remaining:
            field = free.geodesic_from(anchors[order_idx[-1]])
            cells = [free.grid.cell_of(anchors[i]) for i in remaining]
            nxt = remaining[int(np.argmin([field[c[0], c[1]] for c in cells]))]
            order_idx.append(nxt)
            remaining.remove(nxt)
        order = [anchors[i] for i in order_idx]
    legs = [free.shortest_path(a, b) for a, b in zip(order[:-1], order[1:])]
    outbound = np.concatenate([legs[0]] + [leg[1:] for leg in legs[1:]])
    if len(anchors) == 4 and len(scene.rooms) == 1:
        return outbound  # the open-room loop already returns to its start
    # drive back the same way: every place is then seen in both directions, and the coinciding
    # outbound and return frames merge, so branches into rooms join the graph where they meet
    return np.concatenate([outbound, outbound[-2::-1]])


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres of arc length along a polyline."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, arc[-1] + 1e-9, spacing)
    return np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=1)


def tour_poses(path: np.ndarray, config: CollectionConfig) -> np.ndarray:
    """(N, 3) recorded poses every node spacing along a dense path, heading along the smoothed direction."""
    step = 0.01
    dense = resample_path(path, step)
    direction = np.gradient(dense, axis=0)
    window = max(1, int(round(config.heading_smoothing_m / step)))
    kernel = np.ones(window) / window
    smooth = np.stack([np.convolve(direction[:, k], kernel, mode="same") for k in range(2)], axis=1)
    heading = np.arctan2(smooth[:, 1], smooth[:, 0])
    # keep a point once it is a node spacing away (straight line) from the last kept one, so that the
    # map builder, which measures travel between consecutive frames, keeps every recorded frame
    keep, last = [0], dense[0]
    for i in range(1, len(dense)):
        if np.hypot(*(dense[i] - last)) >= config.node_spacing_m:
            keep.append(i)
            last = dense[i]
    return np.column_stack([dense[keep], heading[keep]])


def tour_frames(scene: Scene, robot: RobotConfig | None = None, config: CollectionConfig | None = None, *,
                lighting: Lighting | None = None, renderer: MujocoRenderer | None = None) -> list[Frame]:
    """The mapping tour's frames: RGB-D rendered every node spacing, stamped at the robot's top speed (s)."""
    robot = robot or RobotConfig()
    config = config or CollectionConfig()
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    rng = np.random.default_rng(config.seed)
    poses = tour_poses(tour_path(scene, free, rng), config)
    renderer = renderer or MujocoRenderer(scene, robot, lighting=lighting)
    if lighting is not None:
        renderer.set_lighting(lighting)
    noise = np.column_stack([rng.normal(0, config.pose_noise_m, (len(poses), 2)),
                             rng.normal(0, config.pose_noise_rad, len(poses))])
    frames = []
    for i, pose in enumerate(poses):
        view = renderer.render(pose, labels=False)
        frames.append(Frame(view.rgb, view.depth, tuple(pose + noise[i]), i * config.node_spacing_m / robot.max_speed_mps))
    return frames


def collect_map(scene: Scene, robot: RobotConfig | None = None, config: CollectionConfig | None = None, *,
                lighting: Lighting | None = None, renderer: MujocoRenderer | None = None) -> TopoMap:
    """Drive the mapping tour, render RGB-D at every node spacing, and build the TopoMap."""
    config = config or CollectionConfig()
    frames = tour_frames(scene, robot, config, lighting=lighting, renderer=renderer)
    return build_topomap([frames], MapBuildConfig(node_spacing_m=config.node_spacing_m))
