"""Short-term obstacle memory: the obstacle points the camera saw in the last seconds, kept in the odometry frame.

One forward 90° depth frame leaves most of the robot's surroundings unseen: its sides, everything behind it, and
the floor nearer than the bottom edge of the image (0.57 m ahead for the default mount), where a bed's edge or a
cabinet's corner sits while the robot turns past it. The planner's path check then passes a path that sweeps the
body over them. Falco itself plans on an accumulated map (its launch default is the terrain map built from the
registered scans); with a depth camera the reference notes that a short-term local map is needed.

:class:`ObstacleMemory` keeps the points of the last ``memory_s`` seconds in the odometry frame (the agent's
dead-reckoned pose) and, every cycle, adds to the current cloud the remembered points the current frame cannot
see: outside the image, or hidden behind a nearer surface, or under a pixel without valid depth, as long as they
lie within ``memory_range_m`` of the robot (the body's surroundings; farther out the frame decides). A remembered
point the current frame sees through (its pixel's depth reaches it or beyond) is forgotten: the frame is
authoritative where it looks, so an obstacle that moved away (a person) is cleared as soon as the camera looks
there again. ``memory_s = 0`` plans on the current frame alone, as the paper's P_c^t.

Only static structure is recalled: a remembered point comes back only where obstacle points were seen in its
cell (odometry frame, ``cell_m``) over at least ``memory_static_s``. A person walking past the robot leaves
points in every cell its surface crossed, each for a fraction of a second, and without this rule they came
back as a trail of obstacles beside the robot (ghosts) for ``memory_s`` after the person had walked on; a
wall, a bed's edge or a person who stands still fills its cells for as long as the camera looks at it.
"""

from __future__ import annotations

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera, Pose2D
from egonav.planner import PlannerConfig

__all__ = ["ObstacleMemory"]


class ObstacleMemory:
    """Obstacle points of recent cycles (odometry frame, metres) with the time each was last seen (s).

    ``unrecalled``: (K, 3) base-frame points the last merge kept but did not recall (cells seen for less than
    ``memory_static_s``); reversing keeps clear of them too, where a walker's trail only ends a reverse early
    and a table's edge seen for a moment would be driven into.
    """

    def __init__(self, config: PlannerConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._odom_xy = np.zeros((0, 2))
        self._z = np.zeros(0, dtype=np.float32)
        self._seen_s = np.zeros(0)
        self.unrecalled = np.zeros((0, 3), dtype=np.float32)

    @property
    def size(self) -> int:
        """How many points are remembered."""
        return len(self._z)

    def merge(self, cloud: np.ndarray, depth: np.ndarray, camera: PinholeCamera, mount: CameraMount,
              odom_T_base: Pose2D, time_s: float) -> np.ndarray:
        """``cloud`` ((M, 3) base-frame obstacle points of the current frame) with the remembered points that
        frame cannot see, in the base frame at ``odom_T_base``; the memory then holds both. ``depth`` is the
        frame's planar depth (m, NaN invalid), ``time_s`` its time."""
        c = self.config
        cloud = np.asarray(cloud, dtype=np.float32).reshape(-1, 3)
        if c.memory_s <= 0.0:
            return cloud
        recalled = np.zeros((0, 3), dtype=np.float32)
        keep = np.zeros(0, dtype=bool)
        if self.size:
            xy = odom_T_base.inverse().apply(self._odom_xy)
            points = np.column_stack([xy, self._z]).astype(np.float32)
            keep = ((time_s - self._seen_s <= c.memory_s) & (np.hypot(xy[:, 0], xy[:, 1]) < c.memory_range_m)
                    & ~_seen_through(points, depth, camera, mount, 2.0 * c.cell_m))
            recalled = points[keep]
        self._odom_xy = np.concatenate([odom_T_base.apply(cloud[:, :2].astype(float)), self._odom_xy[keep]])
        self._z = np.concatenate([cloud[:, 2], self._z[keep]])
        self._seen_s = np.concatenate([np.full(len(cloud), float(time_s)), self._seen_s[keep]])
        if len(recalled):  # only the frame's points near the robot can share a cell with a recalled one
            near = np.concatenate([np.hypot(cloud[:, 0], cloud[:, 1]) < c.memory_range_m + 2.0 * c.cell_m,
                                   np.ones(len(recalled), dtype=bool)])
            static = _static(self._odom_xy[near], self._seen_s[near], c.cell_m, c.memory_static_s)[-len(recalled):]
            recalled, self.unrecalled = recalled[static], recalled[~static]
        else:
            self.unrecalled = np.zeros((0, 3), dtype=np.float32)
        return np.concatenate([cloud, recalled])


def _static(odom_xy: np.ndarray, seen_s: np.ndarray, cell_m: float, min_span_s: float) -> np.ndarray:
    """(N,) bool: the point's cell (``cell_m`` grid of the odometry frame) holds points seen over at least
    ``min_span_s`` (latest minus earliest time, s)."""
    if min_span_s <= 0.0:
        return np.ones(len(seen_s), dtype=bool)
    ij = np.floor(odom_xy / cell_m).astype(np.int64)
    _, cell = np.unique(ij[:, 0] * (1 << 32) + ij[:, 1], return_inverse=True)
    first = np.full(cell.max() + 1, np.inf)
    last = np.full(cell.max() + 1, -np.inf)
    np.minimum.at(first, cell, seen_s)
    np.maximum.at(last, cell, seen_s)
    return (last - first)[cell] >= min_span_s - 1e-9


def _seen_through(points: np.ndarray, depth: np.ndarray, camera: PinholeCamera, mount: CameraMount,
                  tolerance_m: float) -> np.ndarray:
    """(N,) bool: the point projects into the image and the pixel's valid depth reaches it (≥ its depth minus
    ``tolerance_m``): the frame shows whether it is still there."""
    optical = (points - mount.base_t_optical()) @ mount.base_R_optical()
    z = optical[:, 2]
    seen = np.zeros(len(points), dtype=bool)
    ahead = z > 1e-3
    if not ahead.any():
        return seen
    u, v = np.rint(camera.project(optical[ahead])).T
    inside = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    index = np.flatnonzero(ahead)[inside]
    observed = np.asarray(depth)[v[inside].astype(int), u[inside].astype(int)]
    with np.errstate(invalid="ignore"):
        seen[index] = observed >= z[index] - tolerance_m  # NaN (no valid depth) compares False: kept
    return seen
