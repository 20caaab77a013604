"""Free space and collisions computed from the scene's boxes in NumPy (no engine involved).

* :func:`occupancy_grid`: cells covered by any box footprint whose height range meets the robot's, plus
  everything outside the floor outline.
* :class:`FreeSpace`: that grid, the clearance of each cell (Euclidean distance transform, metres),
  free space inflated by the robot radius, geodesic distances and shortest paths on it.
* :func:`disk_hits_boxes`: the exact disk-vs-oriented-rectangle test, vectorised over query points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from skimage.graph import MCP_Geometric

from egonav.geometry import GridSpec
from egonav.sim.scene import Scene

__all__ = ["FreeSpace", "disk_hits_boxes", "occupancy_grid"]

OBSTACLE_Z_MIN_M = 0.02  # boxes entirely below this (floors) are not obstacles


def occupancy_grid(scene: Scene, resolution_m: float, robot_height_m: float) -> tuple[GridSpec, np.ndarray]:
    """Boolean occupancy of ``resolution_m`` cells over the scene (True = blocked at a cell centre)."""
    x0, y0, x1, y1 = scene.bounds
    grid = GridSpec.covering(x0 - 0.3, x1 + 0.3, y0 - 0.3, y1 + 0.3, resolution_m)
    centres = grid.centre_of(np.stack(np.meshgrid(np.arange(grid.rows), np.arange(grid.cols), indexing="ij"), -1))
    inside_floor = np.zeros(grid.shape, dtype=bool)
    for fx0, fy0, fx1, fy1 in scene.floor_rects:
        inside_floor |= (centres[..., 0] >= fx0) & (centres[..., 0] <= fx1) & (centres[..., 1] >= fy0) & (centres[..., 1] <= fy1)
    occupied = ~inside_floor
    box_centres, halves, yaws = scene.footprints(OBSTACLE_Z_MIN_M, robot_height_m)
    for (cx, cy), (hx, hy), yaw in zip(box_centres, halves, yaws):
        reach = np.hypot(hx, hy)
        lo = grid.cell_of(np.array([cx - reach, cy - reach])).clip(0, [grid.rows - 1, grid.cols - 1])
        hi = grid.cell_of(np.array([cx + reach, cy + reach])).clip(0, [grid.rows - 1, grid.cols - 1])
        window = centres[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1]
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = window[..., 0] - cx, window[..., 1] - cy
        inside = (np.abs(c * dx + s * dy) <= hx) & (np.abs(-s * dx + c * dy) <= hy)
        occupied[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1] |= inside
    return grid, occupied


def disk_hits_boxes(points_xy: np.ndarray, radius_m: float, centres: np.ndarray, halves: np.ndarray,
                    yaws: np.ndarray) -> np.ndarray:
    """Exact test: does a disk of ``radius_m`` at each point overlap any oriented rectangle?

    Args:
        points_xy: (N, 2) disk centres (m). centres, halves: (K, 2); yaws: (K,) of the rectangles.

    Returns:
        (N,) bool.
    """
    p = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    if len(centres) == 0:
        return np.zeros(len(p), dtype=bool)
    d = p[:, None, :] - centres[None, :, :]
    c, s = np.cos(yaws)[None, :], np.sin(yaws)[None, :]
    local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
    nearest = np.clip(local, -halves[None], halves[None])
    gap2 = ((local - nearest) ** 2).sum(-1)
    return (gap2 < radius_m**2).any(axis=1)


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """Ground-truth free space of a scene for a disk robot.

    Attributes:
        grid: the cell layout; occupied: (rows, cols) bool; clearance_m: distance of each cell centre to
        the nearest occupied cell (m); free: cells where the robot disk fits (clearance > radius).
    """

    grid: GridSpec
    occupied: np.ndarray
    clearance_m: np.ndarray
    free: np.ndarray
    robot_radius_m: float

    @classmethod
    def from_scene(cls, scene: Scene, robot_radius_m: float, robot_height_m: float = 1.0,
                   resolution_m: float = 0.05) -> FreeSpace:
        grid, occupied = occupancy_grid(scene, resolution_m, robot_height_m)
        # distance from a free cell centre to the nearest occupied cell's boundary ≈ EDT − res/2
        clearance = distance_transform_edt(~occupied, sampling=resolution_m) - resolution_m / 2
        clearance[occupied] = 0.0
        return cls(grid, occupied, clearance, clearance > robot_radius_m, robot_radius_m)

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Whether the robot fits at (..., 2) positions (cells outside the grid are not free)."""
        ij = self.grid.cell_of(xy)
        inside = self.grid.contains(ij)
        out = np.zeros(inside.shape, dtype=bool)
        out[inside] = self.free[ij[inside][:, 0], ij[inside][:, 1]]
        return out

    def _costs(self) -> np.ndarray:
        # Prefer the middle of passages: cells within 0.5 m of obstacles cost up to 3× more.
        extra = np.clip((0.5 + self.robot_radius_m - self.clearance_m) / 0.5, 0.0, 1.0) * 2.0
        return np.where(self.free, 1.0 + extra, np.inf)

    def geodesic_from(self, xy: np.ndarray, *, centred: bool = False) -> np.ndarray:
        """(rows, cols) geodesic distance (m) through free space from a point (inf where unreachable).

        With ``centred`` the cost favours the middle of passages (for planning tours), so the values
        are path costs rather than metric lengths.
        """
        start = self._free_cell(xy)
        costs = self._costs() if centred else np.where(self.free, 1.0, np.inf)
        mcp = MCP_Geometric(costs, fully_connected=True)
        dist, _ = mcp.find_costs([tuple(start)])
        return dist * self.grid.resolution_m

    def geodesic_distance(self, a_xy: np.ndarray, b_xy: np.ndarray) -> float:
        """Shortest free-space path length between two points (m); inf if unreachable."""
        field = self.geodesic_from(a_xy)
        i, j = self._free_cell(b_xy)
        return float(field[i, j])

    def shortest_path(self, a_xy: np.ndarray, b_xy: np.ndarray, *, centred: bool = True) -> np.ndarray:
        """(K, 2) cell-centre waypoints from a to b through free space (raises if unreachable)."""
        start, goal = self._free_cell(a_xy), self._free_cell(b_xy)
        costs = self._costs() if centred else np.where(self.free, 1.0, np.inf)
        mcp = MCP_Geometric(costs, fully_connected=True)
        dist, _ = mcp.find_costs([tuple(start)], [tuple(goal)])
        if not np.isfinite(dist[tuple(goal)]):
            raise ValueError(f"no free path from {np.round(a_xy, 2).tolist()} to {np.round(b_xy, 2).tolist()}")
        cells = np.array(mcp.traceback(tuple(goal)))
        return self.grid.centre_of(cells)

    def _free_cell(self, xy: np.ndarray) -> np.ndarray:
        ij = self.grid.cell_of(np.asarray(xy, dtype=float))
        if not self.grid.contains(ij) or not self.free[ij[0], ij[1]]:
            raise ValueError(f"position {np.round(xy, 3).tolist()} is not in free space (inside an obstacle or outside)")
        return ij
