"""Building a topological map from recorded sequences, with revisit merging (paper section III-A)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from egonav.geometry import PinholeCamera
from egonav.params import StageConfig, param
from egonav.topomap.graph import MapView, TopoMap

__all__ = ["Frame", "MapBuildConfig", "build_topomap"]


@dataclass(frozen=True)
class MapBuildConfig(StageConfig):
    """How recorded frames become nodes."""

    node_spacing_m: float = param(0.25, doc="a new node is kept after this much travel since the last kept frame",
                                  unit="m", source="paper Table III (node spacing)", lo=0.01, hi=10.0)
    merge_radius_m: float = param(
        0.2, doc="a kept frame this close to an existing node (any heading) becomes an extra view of it",
        unit="m", source="our choice (below the node spacing, so consecutive nodes never merge)", lo=0.0, hi=10.0,
    )


@dataclass(frozen=True, eq=False)
class Frame:
    """One recorded RGB-D frame with its world pose (x, y, yaw) in metres and radians."""

    rgb: np.ndarray
    depth: np.ndarray | None
    pose: tuple[float, float, float]
    timestamp_s: float


def build_topomap(sequences: Iterable[Iterable[Frame]], config: MapBuildConfig | None = None, *,
                  camera: PinholeCamera | None = None) -> TopoMap:
    """Turn recorded sequences into one map. A frame is a :class:`Frame` or anything with its attributes
    (a :class:`~egonav.topomap.recording.RecordedFrame` decodes its images on access): ``rgb`` and ``depth``
    are read only for the frames kept, so sequences may be streams of any length.

    Within a sequence a frame is kept once the path travelled since the last kept frame reaches
    ``node_spacing_m`` (the first frame is always kept). A kept frame within ``merge_radius_m`` of an
    existing node (any sequence, any heading) is merged into that node as another view, so a revisit
    joins the graph; otherwise it becomes a new node. Consecutive kept frames of a sequence are joined by
    an edge. A merged node keeps the pose of its first view. ``camera``: the recording camera's
    intrinsics, stored with the map where known.
    """
    config = config or MapBuildConfig()
    if config.merge_radius_m >= config.node_spacing_m:
        raise ValueError(
            f"merge_radius_m ({config.merge_radius_m}) must be smaller than node_spacing_m ({config.node_spacing_m}),"
            " or consecutive nodes would merge"
        )
    poses: list[np.ndarray] = []
    views: list[MapView] = []
    view_node: list[int] = []
    edges: set[tuple[int, int]] = set()
    for seq_index, frames in enumerate(sequences):
        previous_node: int | None = None
        last_kept_xy: np.ndarray | None = None
        travelled = 0.0
        last_xy: np.ndarray | None = None
        for frame_index, frame in enumerate(frames):
            pose = np.asarray(frame.pose, dtype=float).reshape(3)
            if not np.isfinite(pose).all():
                raise ValueError(f"sequence {seq_index} frame {frame_index}: pose {pose.tolist()} is not finite")
            xy = pose[:2]
            if last_xy is not None:
                travelled += float(np.linalg.norm(xy - last_xy))
            last_xy = xy
            if last_kept_xy is not None and travelled < config.node_spacing_m - 1e-6:
                continue
            travelled = 0.0
            last_kept_xy = xy
            node = _nearest_node_within(poses, xy, config.merge_radius_m)
            if node is None:
                node = len(poses)
                poses.append(pose)
            views.append(MapView(frame.rgb, frame.depth, seq_index, frame_index, float(frame.timestamp_s), float(pose[2])))
            view_node.append(node)
            if previous_node is not None and previous_node != node:
                edges.add((min(previous_node, node), max(previous_node, node)))
            previous_node = node
    if not poses:
        raise ValueError("no frames were given: a map needs at least one recorded frame")
    edge_array = np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)
    return TopoMap(np.array(poses), tuple(views), np.array(view_node, dtype=np.int64), edge_array, camera=camera)


def _nearest_node_within(poses: list[np.ndarray], xy: np.ndarray, radius: float) -> int | None:
    if not poses or radius <= 0:
        return None
    d = np.linalg.norm(np.asarray(poses)[:, :2] - xy, axis=1)
    best = int(np.argmin(d))
    return best if d[best] <= radius else None
