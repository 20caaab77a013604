"""The bird's-eye traversability grid in the base frame.

Cells are 5 cm (``PerceptionConfig.grid_resolution_m``) over x ∈ [0, max_range], y ∈ [−max_range,
max_range]. Each valid pixel's 3-D point (base frame; every ``grid_column_stride``-th column, every row)
falls in one cell:

* traversable pixels mark the cell traversable and add their confidence;
* non-traversable pixels whose height above the floor lies in [obstacle_min_height, obstacle_max_height]
  mark the cell an obstacle (obstacles win over traversable);
* cells no pixel reaches are unseen: never free.

Traversable cells are closed morphologically (one cell) to fill the gaps between the rows of distant
floor pixels. ``clearance_m`` is the Euclidean distance from each cell to the nearest obstacle cell
(scipy's exact EDT, metres; the sensing range when no obstacle is in view); unseen cells are not
obstacles for the distance, only not free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_closing, distance_transform_edt, uniform_filter

from egonav.geometry import CameraMount, GridSpec, PinholeCamera, point_components
from egonav.perception import PerceptionConfig
from egonav.perception.base import Segmentation

__all__ = ["OBSTACLE", "TRAVERSABLE", "UNSEEN", "BirdsEyeGrid", "birdseye_grid"]

UNSEEN, TRAVERSABLE, OBSTACLE = 0, 1, 2


@dataclass(frozen=True, eq=False)
class BirdsEyeGrid:
    """state: (rows, cols) uint8 of UNSEEN / TRAVERSABLE / OBSTACLE; confidence: mean traversability
    confidence of the cell's pixels (0 where none); clearance_m: distance to the nearest obstacle cell."""

    spec: GridSpec
    state: np.ndarray
    confidence: np.ndarray
    clearance_m: np.ndarray

    @property
    def traversable(self) -> np.ndarray:
        return self.state == TRAVERSABLE


def grid_spec(config: PerceptionConfig) -> GridSpec:
    r = config.max_range_m
    return GridSpec.covering(0.0, r, -r, r, config.grid_resolution_m)


def birdseye_grid(segmentation: Segmentation, depth: np.ndarray, camera: PinholeCamera, mount: CameraMount,
                  config: PerceptionConfig) -> BirdsEyeGrid:
    """Project a segmentation into the base-frame grid."""
    spec = grid_spec(config)
    cs = config.grid_column_stride
    sub = np.ascontiguousarray(depth[:, ::cs], dtype=np.float32)
    x, y, z = point_components(sub, camera.subsampled(1, cs), mount)
    with np.errstate(invalid="ignore"):  # NaN (invalid depth) compares False: such pixels fall in no cell
        rows_f = (x - np.float32(spec.x_min)) / np.float32(spec.resolution_m)
        cols_f = (y - np.float32(spec.y_min)) / np.float32(spec.resolution_m)
        inside = (sub <= config.max_range_m) & (rows_f >= 0) & (rows_f < spec.rows) & (cols_f >= 0) & (cols_f < spec.cols)
    flat = np.where(inside, rows_f, 0).astype(np.int32) * spec.cols + np.where(inside, cols_f, 0).astype(np.int32)
    traversable_pixel = segmentation.traversable[:, ::cs] & inside
    obstacle_pixel = inside & ~segmentation.traversable[:, ::cs] & (z >= config.obstacle_min_height_m) & (
        z <= config.obstacle_max_height_m)
    n = spec.rows * spec.cols
    trav_cells = flat[traversable_pixel]
    trav_count = np.bincount(trav_cells, minlength=n)
    conf_sum = np.bincount(trav_cells, weights=segmentation.confidence[:, ::cs][traversable_pixel], minlength=n)
    obstacle = np.zeros(n, dtype=bool)
    obstacle[flat[obstacle_pixel]] = True
    obstacle = obstacle.reshape(spec.shape)
    traversable = (trav_count > 0).reshape(spec.shape)
    closed = binary_closing(traversable, structure=np.ones((3, 3), dtype=bool)) & ~obstacle
    confidence = np.zeros(n)
    seen = trav_count > 0
    confidence[seen] = conf_sum[seen] / trav_count[seen]
    confidence = confidence.reshape(spec.shape)
    # cells filled by the closing take the mean confidence of their traversable neighbours
    filled = closed & ~traversable
    if filled.any():
        mean_conf = uniform_filter(confidence, 3) / np.maximum(uniform_filter(traversable.astype(float), 3), 1e-9)
        confidence[filled] = mean_conf[filled]
    state = np.full(spec.shape, UNSEEN, dtype=np.uint8)
    state[closed] = TRAVERSABLE
    state[obstacle] = OBSTACLE
    # with no obstacle in view, the clearance is the sensing range (nothing nearer is known)
    clearance = distance_transform_edt(~obstacle, sampling=spec.resolution_m) if obstacle.any() else \
        np.full(spec.shape, config.max_range_m)
    return BirdsEyeGrid(spec, state, np.clip(confidence, 0.0, 1.0).astype(np.float32), clearance.astype(np.float32))
