"""Per-cycle Falco planning: collision counting, goal-likelihood scoring, group selection, retraction.

Each cycle, for the trajectory scale S, tolerance N, horizon R and the refined waypoint w* (base frame):

1. obstacle points farther than R are ignored; the rest are counted per lookup cell;
2. a path is blocked when at least N points lie within the clearance of it (one sparse product over the
   occupied cells); the clearance is the robot's radius plus a margin × S, so a smaller S passes closer
   to obstacles; a point already within the clearance of the robot counts only against the paths that come
   nearer to it than the robot is now (every path starts inside its clearance: the plain rule blocks them
   all, for good, at every heading); paths that leave the camera's field of view are never free (unseen
   is not free);
3. each free path gets a goal likelihood from its point at w*'s range (its end when w* is farther):
   exp(−d² / 2σ²) for the distance d to w* (the paper's "closer to"; the reference has no distance term),
   times Falco's direction factor (1 − (w·Δ)^¼)₊ for the angle Δ between the path's heading there and
   the bearing of w* (the path's true tangent; the reference doubles the end bearing);
4. groups score the sum of their free paths' likelihoods; the group chosen last cycle gets a
   ``hysteresis`` bonus; the best (rotation, group) wins (first maximum, as the reference);
5. with people tracked (``avoidance.enabled``, :mod:`egonav.planner.avoidance`), a path is also blocked where a
   person's predicted position covers it when the robot gets there;
6. nothing free: retract (S −= scale_step with R shrunk in proportion, then R −= horizon_step) and try
   again; still nothing: status "blocked", no path, and the side (``escape_sign``) whose nearest obstacle
   is farther.

A waypoint outside the field of view (behind the robot included) gives status "turn" (turn in place
toward it, never drive into unseen space), and so does one still less than ``turn_hysteresis_deg`` inside
the view's limit while the last cycle turned; one within 0.1 m gives "arrived"; a non-finite one "invalid".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera, point_components, ray_components
from egonav.planner import PlannerConfig
from egonav.planner.avoidance import AvoidanceConfig, People, paths_crossed
from egonav.planner.library import (
    NUM_GROUPS,
    SAMPLE_DR,
    START_LENGTH,
    PathLookup,
    library_paths,
    path_lookup,
    quantise_scale,
)

__all__ = ["FalcoPlanner", "PlanResult", "PlannerParams", "obstacle_cloud"]


@dataclass(frozen=True)
class PlannerParams:
    """S (trajectory scale), N (points that block a path), R (planning horizon, m), V (maximum speed, m/s)."""

    scale: float
    tolerance: int
    horizon_m: float
    speed_mps: float


@dataclass(frozen=True, eq=False)
class PlanResult:
    """status: 'path', 'turn', 'arrived', 'blocked', 'invalid', or 'wait' (set by the agent: blocked with a
    person in the way). path: (K, 2) base-frame polyline from the
    origin (empty unless status is 'path'); params: the S, N, R, V actually used (after retraction);
    levels: retraction levels tried; rotation_deg, group: the choice; free: (paths,) of the last level;
    lookup: that level's lookup (for figures); group_scores: (rotations, 7)."""

    status: str
    path: np.ndarray
    params: PlannerParams
    levels: int
    rotation_deg: float = float("nan")
    group: int = -1
    free: np.ndarray | None = None
    lookup: PathLookup | None = None
    group_scores: np.ndarray | None = None
    reason: str = ""
    escape_sign: float = 0.0


def obstacle_cloud(depth: np.ndarray, camera: PinholeCamera, mount: CameraMount, config: PlannerConfig) -> np.ndarray:
    """(M, 3) base-frame obstacle points from a depth image (every ``cloud_stride``-th row and column):
    height band (min_height, max_height), within the default horizon R0, one point per occupied
    ``cell_m`` voxel (the voxel's centre). Unknown is not free: a pixel without valid depth (NaN, inf,
    ≤ 0) whose ray would meet the floor within R0 puts an obstacle point where it meets it, so no path
    runs over floor the camera did not see."""
    stride = config.cloud_stride
    sub = np.ascontiguousarray(np.asarray(depth, dtype=np.float32)[::stride, ::stride])
    camera = camera.subsampled(stride, stride)
    with np.errstate(invalid="ignore"):
        valid = (sub > 0) & np.isfinite(sub)  # NaN compares False
    x, y, z = point_components(np.where(valid, sub, np.float32(0.0)), camera, mount)
    reach = config.horizon_r0_m
    nxy = int(np.ceil(2 * reach / config.cell_m))
    nz = int(np.ceil((config.max_height_m - config.min_height_m) / config.cell_m))
    occupied = np.zeros(nxy * nxy * nz, dtype=bool)  # a voxel bitmap: O(pixels) instead of a sort
    _mark_voxels(occupied, x[valid], y[valid], z[valid], config, nxy, nz)
    rx, ry, rz = (ray[~valid] for ray in ray_components(camera, mount))
    down = rz < 0
    if down.any():
        origin = mount.base_t_optical().astype(np.float32)
        to_floor = -origin[2] / rz[down]  # metres of planar depth at which the ray meets the floor
        mid_band = np.full(int(down.sum()), 0.5 * (config.min_height_m + config.max_height_m), np.float32)
        _mark_voxels(occupied, to_floor * rx[down] + origin[0], to_floor * ry[down] + origin[1], mid_band, config,
                     nxy, nz)
    keys = np.flatnonzero(occupied)
    voxels = np.stack([keys // (nxy * nz), (keys // nz) % nxy, keys % nz], axis=1).astype(np.float32)
    return (voxels + 0.5) * config.cell_m + np.array([-reach, -reach, config.min_height_m], dtype=np.float32)


def _mark_voxels(occupied: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray, config: PlannerConfig,
                 nxy: int, nz: int) -> None:
    """Set the voxels (``cell_m`` cubes from (−R0, −R0, min_height)) that hold the points (x, y, z; float32
    metres, base frame) within the horizon square and strictly inside the height band."""
    reach = np.float32(config.horizon_r0_m)
    i = np.floor((x + reach) / config.cell_m)
    j = np.floor((y + reach) / config.cell_m)
    k = np.floor((z - np.float32(config.min_height_m)) / config.cell_m)
    inside = (i >= 0) & (i < nxy) & (j >= 0) & (j < nxy) & (z > config.min_height_m) & (z < config.max_height_m)
    occupied[(i[inside].astype(np.int64) * nxy + j[inside].astype(np.int64)) * nz
             + np.minimum(k[inside].astype(np.int64), nz - 1)] = True


def _approaching(lookup: PathLookup, near: np.ndarray) -> np.ndarray:
    """(paths,) how many of the ``near`` points (N, 2; base frame, m; already within the clearance of the robot)
    each path comes nearer to than the robot is now. No path can leave such a point's clearance at once, so
    the clearance rule would block them all and no turn in place could free one; a path that keeps or opens the
    gap is free of it. Sample s is nearer to p than the origin is exactly when s·p > |s|²/2."""
    counts = np.zeros(len(lookup.group))
    if not len(near):
        return counts
    points, weight = np.unique(near, axis=0, return_counts=True)
    reach = int(np.searchsorted(lookup.ranges, 2.0 * np.hypot(points[:, 0], points[:, 1]).max(), side="right"))
    samples = lookup.samples[:, 1:reach].astype(np.float32)  # one beyond 2|p| is farther from p than the origin
    if samples.shape[1] == 0:
        return counts
    half_square = 0.5 * (samples**2).sum(axis=-1, keepdims=True)
    nearer = (samples @ points.T.astype(np.float32) > half_square + 1e-6).any(axis=1)  # (paths, N)
    return nearer @ weight.astype(float)


def _escape_sign(points: np.ndarray, dist: np.ndarray) -> float:
    """+1 (turn left) or −1 (right): toward the half of the view whose nearest obstacle is farther."""
    left, right = dist[points[:, 1] > 0], dist[points[:, 1] <= 0]
    nearest_left = left.min() if len(left) else np.inf
    nearest_right = right.min() if len(right) else np.inf
    return 1.0 if nearest_left >= nearest_right else -1.0


class FalcoPlanner:
    """Plans one cycle at a time; keeps only the last choice and whether it turned (for hysteresis)."""

    def __init__(self, config: PlannerConfig, hfov_deg: float) -> None:
        self.config, self.hfov_deg = config, hfov_deg
        self._last: tuple[float, int] | None = None
        self._turning = False
        start, groups = library_paths()
        first = np.array([np.flatnonzero(groups == g)[0] for g in range(NUM_GROUPS)])
        self._start = start[first, : int(round(START_LENGTH / SAMPLE_DR)) + 1]  # (7, 101, 2) shared first metre

    def reset(self) -> None:
        self._last = None
        self._turning = False

    def clearance_m(self, scale: float) -> float:
        """The footprint radius plus the margin scaled by S (the reference scales its whole 0.45 m by S)."""
        return self.config.robot_radius_m + self.config.clearance_margin_m * quantise_scale(scale)

    def lookup(self, scale: float) -> PathLookup:
        c = self.config
        return path_lookup(scale, self.clearance_m(scale), c.cell_m, self.hfov_deg, c.fov_margin_deg, c.blind_range_m)

    def plan(self, points: np.ndarray, waypoint: np.ndarray, params: PlannerParams, people: People | None = None,
             avoidance: AvoidanceConfig | None = None, *, stop_at_waypoint: bool = True) -> PlanResult:
        """Plan toward ``waypoint`` (x, y[, θ]) through obstacle ``points`` (M, 2 or 3), base frame; with
        ``people`` (and the ``avoidance`` settings) also clear of where they will be (module docstring, step 5).
        ``stop_at_waypoint``: the waypoint is a place to stop (status ``arrived`` within ``arrival_radius_m``);
        False for a waypoint predicted afresh every cycle, which is a direction to go: one nearer than
        ``arrival_radius_m`` is planned for at that range along its bearing (straight ahead where it has none),
        since stopping for it would freeze the frames the next prediction sees.

        Raises:
            ValueError: ``points`` is not a finite (M, 2) or (M, 3) array (an unreadable cloud is no
                evidence of free space).
        """
        if not isinstance(points, np.ndarray) or points.ndim != 2 or points.shape[1] not in (2, 3) \
                or not np.issubdtype(points.dtype, np.number):
            raise ValueError(f"obstacle points must be an (M, 2) or (M, 3) numeric array, got "
                             f"{type(points).__name__} {getattr(points, 'shape', '')}")
        if not np.isfinite(points).all():
            bad = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
            raise ValueError(f"obstacle point {bad} is not finite ({points[bad].tolist()}); drop invalid readings "
                             "before planning (obstacle_cloud does)")
        wp = np.asarray(waypoint, dtype=float).ravel()[:2]
        if wp.size != 2 or not np.isfinite(wp).all():
            return PlanResult("invalid", np.zeros((0, 2)), params, 0, reason="waypoint is not finite")
        rho = float(np.hypot(*wp))
        if rho < self.config.arrival_radius_m:
            if stop_at_waypoint:
                return PlanResult("arrived", np.zeros((0, 2)), params, 0, reason="waypoint reached")
            wp = wp / rho if rho > 0 else np.array([1.0, 0.0])
            wp, rho = wp * self.config.arrival_radius_m, self.config.arrival_radius_m
        bearing = math.degrees(math.atan2(wp[1], wp[0]))
        limit = self.hfov_deg / 2.0 - self.config.fov_margin_deg
        self._turning = abs(bearing) > limit - (self.config.turn_hysteresis_deg if self._turning else 0.0)
        if self._turning:
            return PlanResult("turn", np.zeros((0, 2)), params, 0,
                              reason=f"waypoint at {bearing:.0f}° is outside the camera's view: turn toward it")
        pts = points[:, :2].astype(float)
        dist = np.hypot(pts[:, 0], pts[:, 1])
        scale, horizon = params.scale, params.horizon_m
        c = self.config
        level = 0
        while True:
            level += 1
            within = dist < horizon
            result = self._plan_level(pts[within], dist[within], wp, rho, bearing, scale, horizon, params, level,
                                      people, avoidance)
            if result is not None:
                return result
            if scale >= c.retract_min_scale + c.scale_step - 1e-9:
                horizon *= (scale - c.scale_step) / scale
                scale -= c.scale_step
            else:
                horizon -= c.horizon_step_m
            if horizon < c.retract_min_horizon_m - 1e-9:
                self._last = None
                return PlanResult("blocked", np.zeros((0, 2)), PlannerParams(scale, params.tolerance, horizon,
                                  params.speed_mps), level, reason="every path is blocked at every retraction level",
                                  escape_sign=_escape_sign(pts, dist))

    def _plan_level(self, pts: np.ndarray, dist: np.ndarray, wp: np.ndarray, rho: float, bearing: float, scale: float,
                    horizon: float, params: PlannerParams, level: int, people: People | None,
                    avoidance: AvoidanceConfig | None) -> PlanResult | None:
        c = self.config
        lookup = self.lookup(scale)
        grid = lookup.grid
        near = dist < self.clearance_m(scale)
        far = pts[~near]
        i = np.floor((far[:, 0] - grid.x_min) / grid.resolution_m).astype(np.int64)
        j = np.floor((far[:, 1] - grid.y_min) / grid.resolution_m).astype(np.int64)
        inside = (i >= 0) & (i < grid.rows) & (j >= 0) & (j < grid.cols)
        cells, counts = np.unique(i[inside] * grid.cols + j[inside], return_counts=True)
        blocked = lookup.path_cells[:, cells] @ counts.astype(np.float32) if len(cells) else np.zeros(len(lookup.group))
        blocked = np.asarray(blocked).ravel() + _approaching(lookup, pts[near])
        free = (blocked < params.tolerance) & lookup.in_view
        if people is not None and avoidance is not None and len(people):
            free &= ~paths_crossed(lookup.samples, lookup.arc_m, people, params.speed_mps, self.clearance_m(scale), avoidance)
        k = min(int(np.searchsorted(lookup.ranges, min(rho, lookup.ranges[-1]))), len(lookup.ranges) - 1)
        candidates = np.flatnonzero(free)  # the likelihood of a blocked path is 0: only the free ones are scored
        d2 = ((lookup.samples[candidates, k] - wp) ** 2).sum(axis=1)
        delta = np.abs((lookup.heading_deg[candidates, k] - bearing + 180.0) % 360.0 - 180.0)
        direction = np.clip(1.0 - (c.direction_weight * delta) ** 0.25, 0.0, None)
        likelihood = np.exp(-d2 / (2.0 * c.goal_sigma_m**2)) * direction
        scores = np.bincount(lookup.candidate[candidates], likelihood, minlength=lookup.num_candidates)
        scores = scores.reshape(len(lookup.rotations_deg), NUM_GROUPS)
        if self._last is not None:
            rot, grp = self._last
            hit = lookup.rotation_index(rot)
            if hit is not None:
                scores[hit, grp] *= 1.0 + c.hysteresis
        best = int(np.argmax(scores))
        if scores.flat[best] <= 0.0:
            return None
        r_idx, group = divmod(best, NUM_GROUPS)
        rotation = float(lookup.rotations_deg[r_idx])
        self._last = (rotation, group)
        path = self._start[group] * scale
        a = math.radians(rotation)
        path = path @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        keep = np.hypot(path[:, 0], path[:, 1]) <= min(horizon, rho) + 1e-9
        return PlanResult("path", path[keep], PlannerParams(scale, params.tolerance, horizon, params.speed_mps), level,
                          rotation, group, free, lookup, scores)
