"""Goal arrival by scan registration: is the robot where the goal view was taken?

The tracker says when its match reached the goal node; this module checks that against the depth. Both
depth images (the current one and the goal view's) become 2-D scans: the base-frame points of obstacles
within a height band, one per ``cell_m`` cell of the floor plane. The current scan is aligned to the goal
view's by point-to-point ICP (least-squares rigid fits on nearest neighbours closer than a shrinking gate,
Besl & McKay 1992, in 2-D) from a few starts behind the goal view (the tracker's match may run ahead of
the robot, rarely behind it). The alignment gives the robot's pose in the goal view's frame, hence its
distance to the goal; its *overlap* (the share of points of the smaller scan that lie within
``inlier_m`` of the other after alignment) says whether the two views show the same place at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from egonav.geometry import CameraMount, PinholeCamera, Pose2D, point_components, wrap_angle
from egonav.localization.base import LocalizationConfig

START_STEP_M = 0.75  # ICP starts this far apart behind the goal view: its first gate (0.6 m) reaches between them
START_YAWS_RAD = tuple(math.radians(d) for d in (-20.0, 0.0, 20.0))  # and turned by these, around the match's heading
FACING_TOLERANCE_RAD = math.radians(5.0)  # at the kept goal position, turned this close to the goal view's heading

__all__ = ["ArrivalStep", "GoalArrival", "ScanRegistration", "register_scan", "scan_points", "see_through"]


def scan_points(depth: np.ndarray, camera: PinholeCamera, mount: CameraMount, *, min_height_m: float,
                max_height_m: float, max_range_m: float, cell_m: float, stride: int = 2) -> np.ndarray:
    """(N, 2) float64 base-frame (x forward, y left; m) obstacle points of an H×W planar depth image (m, NaN
    invalid): pixels of every ``stride``-th row and column whose point lies within the height band and within
    ``max_range_m`` of the base, one point per occupied ``cell_m`` floor cell (the cell's centre)."""
    sub = np.asarray(depth, dtype=np.float32)[::stride, ::stride]
    x, y, z = point_components(sub, camera.subsampled(stride, stride), mount)
    with np.errstate(invalid="ignore"):
        keep = (z > min_height_m) & (z < max_height_m) & (x * x + y * y < max_range_m ** 2)
    cx, cy = (np.floor(v[keep] / cell_m).astype(np.int64) for v in (x, y))
    if cx.size == 0:
        return np.zeros((0, 2))
    span = int(cy.max() - cy.min()) + 1  # one integer key per cell, in the (x, y) lexicographic order
    keys = np.unique((cx - cx.min()) * span + (cy - cy.min()))
    cells = np.stack([keys // span + cx.min(), keys % span + cy.min()], axis=1)
    return (cells + 0.5) * cell_m


@dataclass(frozen=True)
class ScanRegistration:
    """The current scan aligned to the goal view's.

    Attributes:
        robot_in_goal: the robot's pose in the goal view's base frame (m, rad).
        overlap: share of the smaller scan's points within the inlier distance of the other scan, in [0, 1].
        rms_m: root-mean-square distance of the current scan's inlier points to their nearest goal point.
    """

    robot_in_goal: Pose2D
    overlap: float
    rms_m: float

    @property
    def distance_m(self) -> float:
        """The robot's distance to where the goal view was taken (m)."""
        return math.hypot(self.robot_in_goal.x, self.robot_in_goal.y)

    def goal_in_robot(self) -> np.ndarray:
        """(2,) the goal view's position in the robot's base frame (m)."""
        t = self.robot_in_goal.inverse()
        return np.array([t.x, t.y])


def see_through(points: np.ndarray, scan: np.ndarray, *, half_fov_rad: float, tolerance_m: float,
                bin_rad: float = math.radians(2.0)) -> float:
    """Share of ``points`` (N, 2; in the frame of the view that took ``scan``) that this view should have seen but
    saw through: within its field of view, nearer by more than ``tolerance_m`` than the nearest obstacle the
    view saw in that bearing bin. Bearings where the view saw nothing count as unknown (no evidence either way);
    0 when no point falls in a bin the view measured."""
    def bins(p: np.ndarray) -> np.ndarray:
        return np.floor((np.arctan2(p[:, 1], p[:, 0]) + half_fov_rad) / bin_rad).astype(np.int64)

    count = int(math.ceil(2 * half_fov_rad / bin_rad))
    nearest = np.full(count, np.inf)
    own = bins(scan)
    inside = (own >= 0) & (own < count)
    np.minimum.at(nearest, own[inside], np.hypot(scan[inside, 0], scan[inside, 1]))
    b = bins(points)
    inside = (b >= 0) & (b < count) & (points[:, 0] > 0)
    inside[inside] = np.isfinite(nearest[b[inside]])
    if not inside.any():
        return 0.0
    rng = np.hypot(points[inside, 0], points[inside, 1])
    return float(np.mean(rng < nearest[b[inside]] - tolerance_m))


def _transform(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(S, N, 2): ``points`` (N, 2) mapped by each of the (S, 3) poses (x, y, yaw)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x, y = points[None, :, 0], points[None, :, 1]
    return np.stack([c * x - s * y + poses[:, 0:1], s * x + c * y + poses[:, 1:2]], axis=-1)


def _icp(scan: np.ndarray, tree: cKDTree, starts: np.ndarray, gates_m: np.ndarray) -> np.ndarray:
    """ICP from each of the (S, 3) start poses at once: each iteration pairs the moved scan points with their
    nearest goal points within the gate and composes the rigid fit of the pairs (2-D Kabsch, solved in closed
    form per start); a start with fewer than 3 pairs stops where it is. Returns the (S, 3) final poses."""
    poses = starts.astype(float).copy()
    active = np.ones(len(poses), dtype=bool)
    for gate in gates_m:
        moved = _transform(poses, scan)
        dist, idx = tree.query(moved.reshape(-1, 2), distance_upper_bound=gate)
        pair = np.isfinite(dist).reshape(moved.shape[:2])
        active &= pair.sum(axis=1) >= 3
        if not active.any():
            break
        weight = (pair & active[:, None]).astype(float)
        target = tree.data[np.minimum(idx, tree.n - 1)].reshape(moved.shape)
        count = np.maximum(weight.sum(axis=1, keepdims=True), 1.0)
        mu_s = (moved * weight[..., None]).sum(axis=1) / count
        mu_t = (target * weight[..., None]).sum(axis=1) / count
        ds, dt = moved - mu_s[:, None], target - mu_t[:, None]
        h = np.einsum("sn,sni,snj->sij", weight, ds, dt)
        turn = np.arctan2(h[:, 0, 1] - h[:, 1, 0], h[:, 0, 0] + h[:, 1, 1])
        c, s = np.cos(turn), np.sin(turn)
        shift = mu_t - np.stack([c * mu_s[:, 0] - s * mu_s[:, 1], s * mu_s[:, 0] + c * mu_s[:, 1]], axis=1)
        x, y = poses[:, 0].copy(), poses[:, 1].copy()
        update = np.stack([c * x - s * y + shift[:, 0], s * x + c * y + shift[:, 1], poses[:, 2] + turn], axis=1)
        poses[active] = update[active]
    return poses


def register_scan(scan: np.ndarray, goal_scan: np.ndarray, *, start_distances_m: tuple[float, ...],
                  start_yaws_rad: tuple[float, ...], inlier_m: float, iterations: int = 15,
                  first_gate_m: float = 0.6) -> ScanRegistration | None:
    """Align ``scan`` (the current view's points, (N, 2), base frame) to ``goal_scan`` (the goal view's).

    ICP runs from every start with the robot ``d`` metres behind the goal view (d in ``start_distances_m``)
    turned by each of ``start_yaws_rad``, its gate shrinking from ``first_gate_m`` to ``inlier_m`` over
    ``iterations``; the alignment of largest overlap is returned (ties: the smaller RMS). None when either
    scan has fewer than 10 points (nothing to register)."""
    if len(scan) < 10 or len(goal_scan) < 10:
        return None
    tree = cKDTree(goal_scan)
    starts = np.array([(-d, 0.0, yaw) for d in start_distances_m for yaw in start_yaws_rad])
    poses = _icp(scan, tree, starts, np.geomspace(first_gate_m, inlier_m, iterations))
    dist, _ = tree.query(_transform(poses, scan).reshape(-1, 2), distance_upper_bound=inlier_m)
    dist = dist.reshape(len(poses), len(scan))
    near = np.isfinite(dist)
    if len(scan) <= len(goal_scan):
        overlap = near.mean(axis=1)
    else:  # the goal scan is the smaller one: the share of its points near the moved scan
        inverse = np.array([Pose2D.from_array(p).inverse().as_array() for p in poses])
        back, _ = cKDTree(scan).query(_transform(inverse, goal_scan).reshape(-1, 2), distance_upper_bound=inlier_m)
        overlap = np.isfinite(back).reshape(len(poses), len(goal_scan)).mean(axis=1)
    squares = np.where(near, dist, 0.0) ** 2
    rms = np.where(near.any(axis=1), np.sqrt(squares.sum(axis=1) / np.maximum(near.sum(axis=1), 1)), np.inf)
    best = int(np.lexsort((rms, -overlap))[0])
    return ScanRegistration(Pose2D.from_array(poses[best]), float(overlap[best]), float(rms[best]))


@dataclass(frozen=True)
class ArrivalStep:
    """What the agent does at the goal node this cycle.

    ``action``: "stop" (this cycle's view registers within the tolerance, and so did the views of the cycles
    before it, ``arrival_confirmations`` in all, agreeing on where the goal is: arrived), "home" (the goal view's
    position, registered now or before and carried by odometry, lies farther: drive to ``goal_xy``, that
    position in the base frame, m), "search" (never registered, or at the carried position without a
    registration now: turn in place at ``omega_radps``, first toward the heading the goal view was taken with
    where that is known, once per kept goal, then looking for the goal view, turning on the way the facing
    turn went; also at the carried position with an unconfirmed registration now, turned from that heading:
    the turn toward it takes the confirming view),
    "lost" (the searches, together ``arrival_search_turn_deg``, found nothing, or the arrival took too long:
    the match that put the robot at the goal is wrong). ``registration``: this cycle's, when accepted.
    """

    action: str
    registration: ScanRegistration | None = None
    goal_xy: np.ndarray | None = None
    omega_radps: float = 0.0


class GoalArrival:
    """The arrival check of one episode: registration of the current depth against the goal view's.

    Call :meth:`step` on every cycle from the first whose track is at the goal node until it decides (the
    check is :attr:`active` meanwhile, with the :attr:`goal_view` it registers to, even where the track falls
    back from the goal node); :meth:`reset` when the robot leaves it (a new route after a relocalization). A
    registered goal is kept in the odometry frame, so that the robot homes on it through cycles whose view
    does not register (turning toward it, passing a door frame)."""

    def __init__(self, config: LocalizationConfig, camera: PinholeCamera, mount: CameraMount, *, min_height_m: float,
                 max_height_m: float, turn_rate_radps: float, control_period_s: float) -> None:
        self.config, self.camera, self.mount = config, camera, mount
        self._scan = dict(min_height_m=min_height_m, max_height_m=max_height_m,
                          max_range_m=config.arrival_scan_range_m, cell_m=config.arrival_cell_m)
        self.turn_rate, self.dt = turn_rate_radps, control_period_s
        self._start_distances_m = tuple(np.arange(0.0, config.arrival_start_back_m + 1e-9, START_STEP_M))
        self._goal_scans: dict[int, np.ndarray] = {}  # view id → its scan, within one map
        self.reset()

    def reset(self) -> None:
        """Forget the arrival and the goal scans (the next map's views have other depths under the same ids)."""
        self._searched_rad = 0.0
        self._elapsed_s = 0.0
        self._goal_in_odometry: Pose2D | None = None  # the goal view's pose in the odometry frame, once registered
        self._agreeing = 0  # accepted registrations in consecutive cycles, each agreeing with the one before
        self._goal_overlap = 0.0  # the overlap of the registrations that put the kept goal there (the best)
        self._faced = False  # stood at the kept goal facing the goal view's heading, and saw nothing that registers
        self._search_sign = 1.0  # the search turns on the way the last facing turn went (+1: counter-clockwise)
        self._goal_scans.clear()
        self.goal_view: int | None = None

    @property
    def active(self) -> bool:
        """An arrival check has begun in this route and has not been reset."""
        return self.goal_view is not None

    def register(self, depth: np.ndarray, goal_depth: np.ndarray, goal_view: int) -> ScanRegistration | None:
        """This view registered to goal view ``goal_view`` (depth ``goal_depth``, taken by the same camera), when
        the alignment is accepted: overlap ≥ arrival_min_overlap and neither view sees through more than
        arrival_max_see_through of the other's points; None otherwise."""
        c = self.config
        if goal_view not in self._goal_scans:
            self._goal_scans[goal_view] = scan_points(goal_depth, self.camera, self.mount, **self._scan)
        goal_scan = self._goal_scans[goal_view]
        scan = scan_points(depth, self.camera, self.mount, **self._scan)
        reg = register_scan(scan, goal_scan, start_distances_m=self._start_distances_m, start_yaws_rad=START_YAWS_RAD,
                            inlier_m=c.arrival_inlier_m)
        if reg is None or reg.overlap < c.arrival_min_overlap:
            return None
        half_fov = self.camera.hfov_rad / 2
        through = max(see_through(reg.robot_in_goal.inverse().apply(goal_scan), scan, half_fov_rad=half_fov,
                                  tolerance_m=c.arrival_see_through_m),
                      see_through(reg.robot_in_goal.apply(scan), goal_scan, half_fov_rad=half_fov,
                                  tolerance_m=c.arrival_see_through_m))
        return reg if through <= c.arrival_max_see_through else None

    def step(self, depth: np.ndarray, goal_depth: np.ndarray, goal_view: int, odometry: Pose2D) -> ArrivalStep:
        """One cycle at the goal node; ``odometry``: the robot's pose in the odometry frame (dead-reckoned)."""
        c = self.config
        self.goal_view = goal_view
        self._elapsed_s += self.dt
        if self._elapsed_s > c.arrival_timeout_s:
            return ArrivalStep("lost")
        reg = self.register(depth, goal_depth, goal_view)
        if reg is not None:
            goal = odometry @ reg.robot_in_goal.inverse()
            kept = self._goal_in_odometry
            if kept is not None and goal.distance_to(kept) > c.arrival_tolerance_m and reg.overlap < self._goal_overlap:
                reg = None  # contradicts the kept goal, which overlapped better: one of the two is wrong
            else:  # the kept goal is last cycle's where that cycle registered (self._agreeing > 0)
                in_a_row = self._agreeing > 0 and goal.distance_to(kept) <= c.arrival_tolerance_m
                self._agreeing = self._agreeing + 1 if in_a_row else 1
                self._goal_in_odometry, self._goal_overlap = goal, max(reg.overlap, self._goal_overlap)
                self._faced = False
        if reg is None:
            self._agreeing = 0
        if reg is not None and reg.distance_m <= c.arrival_tolerance_m and self._agreeing >= c.arrival_confirmations:
            return ArrivalStep("stop", reg, reg.goal_in_robot())
        if self._goal_in_odometry is not None:
            goal = odometry.inverse() @ self._goal_in_odometry  # the goal view's pose in the base frame
            goal_xy = np.array([goal.x, goal.y])
            there = math.hypot(*goal_xy) <= c.arrival_tolerance_m
            off_heading = wrap_angle(goal.yaw)
            if there and not self._faced and abs(off_heading) > FACING_TOLERANCE_RAD:
                # where the goal view was taken: face the way it looked (once; then the search turns on from there)
                omega = float(np.clip(off_heading / self.dt, -self.turn_rate, self.turn_rate))
                self._search_sign = math.copysign(1.0, omega)
                return ArrivalStep("search", reg, goal_xy, omega)
            if reg is not None or not there:
                return ArrivalStep("home", reg, goal_xy)
            self._faced = True
        if self._searched_rad >= math.radians(c.arrival_search_turn_deg):
            return ArrivalStep("lost")
        self._searched_rad += self.turn_rate * self.dt
        return ArrivalStep("search", omega_radps=self._search_sign * self.turn_rate)
