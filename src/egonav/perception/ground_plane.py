"""Weight-free traversability from depth alone: the floor plane near the mounting prior, refined by RANSAC.

Steps: back-project valid depth into the base frame (camera mounting known); hypothesise planes from
random point triples among points within 15 cm of the prior floor z = 0 whose normal is within 20° of up;
keep the plane with most inliers (within the floor tolerance), refine it by least squares on its
inliers; a pixel is traversable when its height above that plane is within the tolerance and its local
normal (from depth gradients) is within ``max_normal_tilt_deg`` of the plane's. Confidence =
exp(−½ (h / tol)²) × the normal term; 0 where depth is invalid. With too little floor in view, the
prior plane z = 0 is used.

Failure modes: low obstacles below the tolerance (cables, thresholds), negative obstacles (stairs down,
holes: they appear only as missing floor), ramps and several floor levels, reflective or black floors
and glass (missing or wrong depth), and overhangs such as table tops: the floor under a table is
labelled traversable although the robot does not fit (the bird's-eye grid's height band catches the
table top as an obstacle).
"""

from __future__ import annotations

import math

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera, point_components
from egonav.perception import PerceptionConfig
from egonav.perception.base import Segmentation, check_rgbd

__all__ = ["GroundPlaneSegmenter", "fit_floor_plane", "ground_plane_segmenter"]

_PRIOR_BAND_M = 0.15
_MIN_FLOOR_POINTS = 50
_SCORING_POINTS = 800  # hypotheses are scored on a random subset of the candidate floor points


def fit_floor_plane(points: np.ndarray, config: PerceptionConfig, rng: np.random.Generator) -> np.ndarray:
    """(a, b, c) of the floor z = a·x + b·y + c from (N, 3) base-frame points; the prior (0, 0, 0) when too few."""
    near = points[np.abs(points[:, 2]) < _PRIOR_BAND_M]
    if len(near) < _MIN_FLOOR_POINTS:
        return np.zeros(3)
    tol = config.floor_tolerance_m
    triples = near[rng.integers(0, len(near), (config.ransac_iterations, 3))]  # (I, 3, 3)
    normal = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normal, axis=1)
    ok = length > 1e-9
    normal[ok] /= length[ok, None]
    normal *= np.sign(normal[:, 2:3] + 1e-12)
    ok &= normal[:, 2] > math.cos(math.radians(config.max_normal_tilt_deg))
    best = np.zeros(3)
    if ok.any():
        n, p0 = normal[ok], triples[ok, 0]
        offsets = -(n * p0).sum(axis=1)
        scored = near[rng.integers(0, len(near), _SCORING_POINTS)] if len(near) > _SCORING_POINTS else near
        k = int(np.argmax((np.abs(scored @ n.T + offsets) < tol).sum(axis=0)))
        inliers = near[np.abs(near @ n[k] + offsets[k]) < tol]
        if len(inliers) >= 3:
            best = _least_squares_plane(inliers.astype(np.float64))
    return best


def _least_squares_plane(points: np.ndarray) -> np.ndarray:
    """(a, b, c) minimising Σ (a·x + b·y + c − z)² over (N, 3) points, by the 3×3 normal equations
    (the prior (0, 0, 0) when they are singular: the points lie on one line)."""
    x, y, z = points.T
    n = float(len(points))
    sx, sy = x.sum(), y.sum()
    gram = np.array([[x @ x, x @ y, sx], [x @ y, y @ y, sy], [sx, sy, n]])
    try:
        return np.linalg.solve(gram, np.array([x @ z, y @ z, z.sum()]))
    except np.linalg.LinAlgError:
        return np.zeros(3)


def _normal_agreement(x: np.ndarray, y: np.ndarray, z: np.ndarray, plane_normal: np.ndarray,
                      cos_limit: float) -> np.ndarray:
    """(h, w) in [0, 1]: how closely each point's local normal (the cross product of its neighbours'
    differences along the row and the column) follows ``plane_normal``: 0 at ``cos_limit`` or worse, 1 when
    parallel, and 1 where the normal is undefined (the border, invalid neighbours)."""
    ux, uy, uz = (a[1:-1, 2:] - a[1:-1, :-2] for a in (x, y, z))
    vx, vy, vz = (a[2:, 1:-1] - a[:-2, 1:-1] for a in (x, y, z))
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_tilt = np.abs(nx * plane_normal[0] + ny * plane_normal[1] + nz * plane_normal[2]) / np.sqrt(
            nx * nx + ny * ny + nz * nz)
    term = np.ones(x.shape, dtype=np.float32)
    term[1:-1, 1:-1] = np.clip((np.nan_to_num(cos_tilt, nan=1.0) - cos_limit) / (1.0 - cos_limit), 0.0, 1.0)
    return term


class GroundPlaneSegmenter:
    """Depth-only floor segmentation (the default segmenter)."""

    name = "ground-plane"

    def __init__(self, camera: PinholeCamera, mount: CameraMount, config: PerceptionConfig | None = None) -> None:
        self.camera, self.mount = camera, mount
        self.config = config or PerceptionConfig()
        self._rng = np.random.default_rng(self.config.seed)
        self.threshold = 0.5

    def reset(self) -> None:
        """Reseed the RANSAC sampling, so every episode draws the same hypotheses from its first frame."""
        self._rng = np.random.default_rng(self.config.seed)

    def segment(self, rgb: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None = None) -> Segmentation:
        """Floor of one frame from its depth alone (``labels`` are not used)."""
        check_rgbd(rgb, depth)
        c = self.config
        stride = c.segmentation_stride
        if depth.shape != (self.camera.height, self.camera.width):
            raise ValueError(f"depth is {depth.shape}, the camera is {self.camera.height}×{self.camera.width}")
        small = depth[::stride, ::stride]
        with np.errstate(invalid="ignore"):
            small = np.where((small > 0) & (small <= c.max_range_m), small, np.nan).astype(np.float32)  # NaN fails both
        x, y, z = point_components(small, self.camera.subsampled(stride, stride), self.mount)
        valid = np.isfinite(z)
        plane = fit_floor_plane(np.column_stack([x[valid], y[valid], z[valid]]), c, self._rng) if valid.any() \
            else np.zeros(3)
        height = z - (plane[0] * x + plane[1] * y + plane[2])
        plane_normal = np.array([-plane[0], -plane[1], 1.0]) / math.sqrt(plane[0] ** 2 + plane[1] ** 2 + 1.0)
        normal_term = _normal_agreement(x, y, z, plane_normal, math.cos(math.radians(c.max_normal_tilt_deg)))
        tol = c.floor_tolerance_m
        confidence = np.where(valid, np.exp(-0.5 * (height / tol) ** 2) * normal_term, 0.0).astype(np.float32)
        h, w = depth.shape
        rows, cols = confidence.shape
        full = np.broadcast_to(confidence[:, None, :, None], (rows, stride, cols, stride)).reshape(
            rows * stride, cols * stride)[:h, :w]
        full = np.where(np.isfinite(depth), full, np.float32(0.0))
        return Segmentation(full >= self.threshold, full)


def ground_plane_segmenter(config: PerceptionConfig, camera: PinholeCamera, mount: CameraMount) -> GroundPlaneSegmenter:
    """Registry factory of ``ground-plane``."""
    return GroundPlaneSegmenter(camera, mount, config)
