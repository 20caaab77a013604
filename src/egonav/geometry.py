"""Planar poses, the pinhole camera, depth back-projection and metric grids.

Conventions (ROS REP-103):

* base frame: x forward, y left, z up; origin on the floor under the robot's centre.
* camera optical frame: z forward, x right, y down.
* A pose ``a_T_b`` maps coordinates expressed in frame ``b`` into frame ``a``:
  ``p_a = a_T_b.apply(p_b)``, and ``a_T_c = a_T_b @ b_T_c``.
* Angles are radians, lengths metres, unless a name says otherwise (``hfov_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "CameraMount",
    "GridSpec",
    "PinholeCamera",
    "Pose2D",
    "depth_to_points_base",
    "distance_to_polyline",
    "pixel_rays_base",
    "point_components",
    "ray_components",
    "relative_poses",
    "wrap_angle",
]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """(K,) Euclidean distance (m) of (K, 2) points to a (L, 2) polyline (a single point when L = 1)."""
    points, polyline = np.asarray(points, float), np.asarray(polyline, float)
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(np.einsum("kld,ld->kl", points[:, None] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - nearest, axis=2).min(axis=1)


def wrap_angle(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap angles (radians) into [-pi, pi); a scalar in gives a float out."""
    wrapped = (np.asarray(angle_rad, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


@dataclass(frozen=True)
class Pose2D:
    """An SE(2) pose ``a_T_b``: frame ``b``'s origin at (x, y) in ``a``, rotated by ``yaw`` (CCW, rad)."""

    x: float
    y: float
    yaw: float

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.x, self.y, self.yaw)):
            raise ValueError(f"Pose2D needs finite values, got ({self.x}, {self.y}, {self.yaw})")
        object.__setattr__(self, "yaw", float(wrap_angle(float(self.yaw))))

    @classmethod
    def identity(cls) -> Pose2D:
        return cls(0.0, 0.0, 0.0)

    @classmethod
    def from_array(cls, xyyaw: np.ndarray | tuple[float, float, float]) -> Pose2D:
        x, y, yaw = (float(v) for v in np.asarray(xyyaw, dtype=float).reshape(3))
        return cls(x, y, yaw)

    def as_array(self) -> np.ndarray:
        """(3,) float64 array (x, y, yaw)."""
        return np.array([self.x, self.y, self.yaw])

    def matrix(self) -> np.ndarray:
        """3×3 homogeneous matrix."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    def __matmul__(self, other: Pose2D) -> Pose2D:
        """Composition ``a_T_c = a_T_b @ b_T_c``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.yaw + other.yaw,
        )

    def inverse(self) -> Pose2D:
        """``b_T_a`` for ``self = a_T_b``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, -self.yaw)

    def apply(self, points_b: np.ndarray) -> np.ndarray:
        """Map (..., 2) points from frame ``b`` into frame ``a``."""
        pts = np.asarray(points_b, dtype=float)
        if pts.shape[-1] != 2:
            raise ValueError(f"points must have shape (..., 2), got {pts.shape}")
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        return pts @ rot.T + np.array([self.x, self.y])

    def distance_to(self, other: Pose2D) -> float:
        """Euclidean distance between the two origins (m)."""
        return math.hypot(self.x - other.x, self.y - other.y)


def relative_poses(world_T_a: np.ndarray, world_T_b: np.ndarray) -> np.ndarray:
    """Vectorised ``a_T_b = inv(world_T_a) @ world_T_b`` for (N, 3) arrays of (x, y, yaw)."""
    a = np.asarray(world_T_a, dtype=float).reshape(-1, 3)
    b = np.asarray(world_T_b, dtype=float).reshape(-1, 3)
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    out = np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[:, 2] - a[:, 2])], axis=1)
    return out


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole intrinsics in pixels; pixel (u, v) = (column, row), centre of the top-left pixel = (0, 0)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera resolution must be positive, got {self.width}×{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> PinholeCamera:
        """Square pixels, principal point at the image centre, horizontal field of view in degrees."""
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"hfov_deg must be in (0, 180), got {hfov_deg}")
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan((self.width / 2.0) / self.fx)

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan((self.height / 2.0) / self.fy)

    def subsampled(self, row_stride: int, col_stride: int) -> PinholeCamera:
        """The camera of ``image[::row_stride, ::col_stride]`` (pixel (u, v) there is (u·cs, v·rs) here)."""
        return PinholeCamera(len(range(0, self.width, col_stride)), len(range(0, self.height, row_stride)),
                             self.fx / col_stride, self.fy / row_stride, self.cx / col_stride, self.cy / row_stride)

    def matrix(self) -> np.ndarray:
        """3×3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_optical: np.ndarray) -> np.ndarray:
        """(N, 3) optical-frame points with z > 0 → (N, 2) pixel coordinates (u, v)."""
        p = np.asarray(points_optical, dtype=float).reshape(-1, 3)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)

    def unproject(self, depth: np.ndarray) -> np.ndarray:
        """H×W planar depth (m, NaN invalid) → H×W×3 points in the optical frame (NaN where invalid)."""
        depth = np.asarray(depth)
        if depth.shape != (self.height, self.width):
            raise ValueError(f"depth has shape {depth.shape}, camera expects ({self.height}, {self.width})")
        u = (np.arange(self.width, dtype=np.float32) - np.float32(self.cx)) / np.float32(self.fx)
        v = (np.arange(self.height, dtype=np.float32) - np.float32(self.cy)) / np.float32(self.fy)
        z = depth.astype(np.float32, copy=False)
        return np.stack([z * u[None, :], z * v[:, None], z], axis=-1)


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the robot: optical centre ``height_m`` above the floor, ``forward_m``
    ahead of the base origin, pitched down by ``pitch_down_deg`` (0 = looking horizontally)."""

    height_m: float = 0.88  # LoCoBot-like robot of the paper's simulation (DESIGN.md section 6)
    pitch_down_deg: float = 0.0
    forward_m: float = 0.0

    def base_R_optical(self) -> np.ndarray:
        """Rotation taking optical-frame vectors into the base frame."""
        p = math.radians(self.pitch_down_deg)
        # Level camera: optical z → base x, optical x → base −y, optical y → base −z.
        level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        # Pitch down = rotation about base y by +p (x forward tilts toward −z).
        pitch = np.array([[math.cos(p), 0.0, math.sin(p)], [0.0, 1.0, 0.0], [-math.sin(p), 0.0, math.cos(p)]])
        return pitch @ level

    def base_t_optical(self) -> np.ndarray:
        return np.array([self.forward_m, 0.0, self.height_m])


@lru_cache(maxsize=16)
def pixel_rays_base(camera: PinholeCamera, mount: CameraMount) -> np.ndarray:
    """(H·W, 3) float32: for each pixel (row-major), the base-frame vector that one metre of planar
    depth moves along; a pixel's point is ``mount.base_t_optical() + depth · ray``. Cached per camera."""
    u = (np.arange(camera.width, dtype=np.float64) - camera.cx) / camera.fx
    v = (np.arange(camera.height, dtype=np.float64) - camera.cy) / camera.fy
    optical = np.stack(np.broadcast_arrays(u[None, :], v[:, None], 1.0), axis=-1).reshape(-1, 3)
    rays = (optical @ mount.base_R_optical().T).astype(np.float32)
    rays.setflags(write=False)
    return rays


@lru_cache(maxsize=16)
def ray_components(camera: PinholeCamera, mount: CameraMount) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`pixel_rays_base` as three read-only H×W float32 arrays (x, y, z components). Cached per camera."""
    rays = pixel_rays_base(camera, mount)
    parts = tuple(np.ascontiguousarray(rays[:, k].reshape(camera.height, camera.width)) for k in range(3))
    for part in parts:
        part.setflags(write=False)
    return parts


def point_components(depth: np.ndarray, camera: PinholeCamera, mount: CameraMount) -> tuple[np.ndarray, ...]:
    """The base-frame points of a depth image as three H×W float32 arrays (x forward, y left, z up; metres;
    NaN where depth is NaN): the points of :func:`depth_to_points_base` by component, for per-pixel arithmetic."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth has shape {depth.shape}, camera expects ({camera.height}, {camera.width})")
    origin = mount.base_t_optical().astype(np.float32)
    return tuple(depth * ray + origin[k] for k, ray in enumerate(ray_components(camera, mount)))


def depth_to_points_base(depth: np.ndarray, camera: PinholeCamera, mount: CameraMount) -> np.ndarray:
    """Back-project a depth image into the base frame.

    Args:
        depth: H×W float planar depth in metres; NaN marks invalid pixels.
        camera: intrinsics matching ``depth``'s shape.
        mount: the camera's pose on the robot.

    Returns:
        H×W×3 float32 points (x forward, y left, z up, metres); NaN where depth is invalid.
    """
    return np.stack(point_components(depth, camera, mount), axis=-1)


@dataclass(frozen=True)
class GridSpec:
    """A metric 2-D grid: cell (i, j) covers x in [x_min + i·res, x_min + (i+1)·res) and likewise y with j.

    Row index i runs along x, column index j along y, so ``array[i, j]`` is at (x_i, y_j).
    """

    x_min: float
    y_min: float
    resolution_m: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not self.resolution_m > 0:
            raise ValueError(f"grid resolution must be positive, got {self.resolution_m}")
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"grid shape must be positive, got {self.rows}×{self.cols}")

    @classmethod
    def covering(cls, x_min: float, x_max: float, y_min: float, y_max: float, resolution_m: float) -> GridSpec:
        """The smallest grid of the given resolution whose cells cover the rectangle."""
        rows = max(1, math.ceil((x_max - x_min) / resolution_m - 1e-9))
        cols = max(1, math.ceil((y_max - y_min) / resolution_m - 1e-9))
        return cls(x_min, y_min, resolution_m, rows, cols)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) metric points → (..., 2) int cell indices (may lie outside the grid)."""
        p = np.asarray(xy, dtype=float)
        ij = np.floor((p - np.array([self.x_min, self.y_min])) / self.resolution_m)
        return ij.astype(np.int64)

    def centre_of(self, ij: np.ndarray) -> np.ndarray:
        """(..., 2) cell indices → (..., 2) metric cell centres."""
        c = np.asarray(ij, dtype=float)
        return (c + 0.5) * self.resolution_m + np.array([self.x_min, self.y_min])

    def contains(self, ij: np.ndarray) -> np.ndarray:
        """Boolean mask of indices that lie inside the grid."""
        c = np.asarray(ij)
        return (c[..., 0] >= 0) & (c[..., 0] < self.rows) & (c[..., 1] >= 0) & (c[..., 1] < self.cols)
