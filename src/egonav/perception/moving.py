"""Moving obstacles from consecutive depth frames: clusters, a constant-velocity Kalman filter per track.

Each cycle takes the obstacle points the depth camera sees (base frame, e.g. the OBSTACLE cells of the
bird's-eye grid, :func:`obstacle_points`) and the robot's odometry pose, and returns the tracked obstacles
in the odometry frame with position, velocity and their covariance:

1. **Points to the odometry frame** with the pose (without odometry pass the identity: the estimates are
   then relative to the robot).
2. **Clusters**: the points' cells on a ``cluster_cell_m`` grid, grown by one cell so that points up to
   two cells apart join (the outline of a person seen through noisy depth stays one cluster), 8-connected
   components with at least ``min_points`` points. A cluster wider than ``max_extent_m`` is scenery (walls, furniture) and is not
   tracked: a person is at most about 0.6 m across, a wall is long. What a person touches merges with it
   and is lost while it does (a limitation: the wall-side of a corridor).
3. **Association**: each track's prediction to the cluster centroids, globally (Hungarian, SciPy) on the
   Mahalanobis distance of the predicted position, within ``gate_sigmas`` and ``gate_m``.
4. **Kalman filter** per track, state (x, y, vx, vy) in the odometry frame: constant velocity with white
   acceleration noise of density ``accel_sigma_mps2``² (the discrete model's Q over Δt), the centroid
   measured with ``centroid_sigma_m`` per axis; a new track starts at its centroid with zero velocity of
   standard deviation ``initial_speed_sigma_mps``. A track unseen for more than ``max_missed`` cycles is
   dropped.
5. **Moving**: a track with at least ``min_updates`` measurements whose speed exceeds both
   ``moving_speed_mps`` and ``moving_sigmas`` standard deviations of its speed. Static obstacles the size
   of a person (a chair, a plant) stay tracked with a speed near zero and are not moving.

Error figures on synthetic tracks with known velocities (:mod:`egonav.perception.synthetic_tracks`):
``python benchmarks/moving_obstacles.py``
(docs/planner.md, "Moving obstacles").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import binary_dilation, label
from scipy.optimize import linear_sum_assignment

from egonav.geometry import Pose2D

__all__ = ["MovingObstacleTracker", "TrackedObstacle", "TrackerParams", "cluster_points", "constant_velocity_model",
           "obstacle_points"]


@dataclass(frozen=True)
class TrackerParams:
    """The tracker's settings (metres, seconds)."""

    cluster_cell_m: float = 0.1
    min_points: int = 3
    max_extent_m: float = 1.0
    gate_m: float = 1.0
    gate_sigmas: float = 4.0
    accel_sigma_mps2: float = 1.0
    centroid_sigma_m: float = 0.05
    initial_speed_sigma_mps: float = 1.5
    max_missed: int = 3
    min_updates: int = 3
    moving_speed_mps: float = 0.15
    moving_sigmas: float = 2.0

    def __post_init__(self) -> None:
        positive = ("cluster_cell_m", "max_extent_m", "gate_m", "gate_sigmas", "accel_sigma_mps2",
                    "centroid_sigma_m", "initial_speed_sigma_mps")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"TrackerParams.{name} must be positive, got {getattr(self, name)}")
        if self.min_points < 1 or self.max_missed < 0 or self.min_updates < 1:
            raise ValueError("TrackerParams: min_points and min_updates must be ≥ 1, max_missed ≥ 0")


@dataclass(frozen=True)
class TrackedObstacle:
    """One tracked obstacle in the odometry frame: ``position`` (2,) m, ``velocity`` (2,) m/s, ``covariance``
    (4, 4) of (x, y, vx, vy); ``updates``: measurements so far; ``missed``: cycles since the last one."""

    track_id: int
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    updates: int
    missed: int
    moving: bool

    @property
    def speed_mps(self) -> float:
        return float(np.hypot(*self.velocity))

    @property
    def position_sigma_m(self) -> float:
        """Root-mean-square standard deviation of the position over both axes."""
        return float(np.sqrt(np.trace(self.covariance[:2, :2]) / 2.0))

    @property
    def velocity_sigma_mps(self) -> float:
        """Root-mean-square standard deviation of the velocity over both axes."""
        return float(np.sqrt(np.trace(self.covariance[2:, 2:]) / 2.0))

    def predicted_position(self, horizon_s: float) -> np.ndarray:
        """Where the constant-velocity model puts the obstacle ``horizon_s`` from now (odometry frame, m)."""
        return self.position + self.velocity * horizon_s


def obstacle_points(grid) -> np.ndarray:
    """(N, 2) base-frame centres (m) of a :class:`~egonav.perception.birdseye.BirdsEyeGrid`'s obstacle cells."""
    from egonav.perception.birdseye import OBSTACLE

    return grid.spec.centre_of(np.argwhere(grid.state == OBSTACLE))


def cluster_points(points: np.ndarray, cell_m: float, min_points: int = 1, grow_cells: int = 1) -> list[np.ndarray]:
    """Points (N, 2) grouped by 8-connected occupied cells of size ``cell_m``, the occupied cells first grown by
    ``grow_cells`` (points up to 2·grow_cells empty cells apart join): a list of (n_k, 2) arrays with
    ``n_k ≥ min_points``, in row-major order of their cells."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) == 0:
        return []
    cells = np.floor(points / cell_m).astype(np.int64)
    local = cells - cells.min(axis=0) + grow_cells
    occupied = np.zeros(local.max(axis=0) + 1 + grow_cells, dtype=bool)
    occupied[local[:, 0], local[:, 1]] = True
    square = np.ones((3, 3), dtype=bool)
    if grow_cells:
        occupied = binary_dilation(occupied, structure=square, iterations=grow_cells)
    labels, count = label(occupied, structure=square)
    point_labels = labels[local[:, 0], local[:, 1]]
    clusters = [points[point_labels == k] for k in range(1, count + 1)]
    return [c for c in clusters if len(c) >= min_points]


def constant_velocity_model(dt_s: float, accel_sigma_mps2: float) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of the constant-velocity model over ``dt_s`` for state (x, y, vx, vy), white acceleration of
    standard deviation ``accel_sigma_mps2`` per axis (the discrete white-noise-acceleration model)."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt_s
    q1 = accel_sigma_mps2 ** 2 * np.array([[dt_s ** 4 / 4, dt_s ** 3 / 2], [dt_s ** 3 / 2, dt_s ** 2]])
    q = np.zeros((4, 4))
    for axis in (0, 1):
        q[np.ix_([axis, axis + 2], [axis, axis + 2])] = q1
    return f, q


_H = np.hstack([np.eye(2), np.zeros((2, 2))])


@dataclass
class _Track:
    track_id: int
    state: np.ndarray
    covariance: np.ndarray
    updates: int = 1
    missed: int = 0


@dataclass
class MovingObstacleTracker:
    """Tracks obstacles across cycles (module docstring). Call :meth:`update` once per depth frame."""

    params: TrackerParams = field(default_factory=TrackerParams)
    _tracks: list[_Track] = field(default_factory=list, init=False)
    _time_s: float | None = field(default=None, init=False)
    _next_id: int = field(default=0, init=False)

    def reset(self) -> None:
        self._tracks, self._time_s, self._next_id = [], None, 0

    def update(self, points_base: np.ndarray, time_s: float, odom_T_base: Pose2D | None = None
               ) -> tuple[TrackedObstacle, ...]:
        """Fold in one frame's obstacle points (N, 2, base frame, m) seen at ``time_s`` with the robot at
        ``odom_T_base``; return every live track in the odometry frame."""
        points = np.asarray(points_base, dtype=float).reshape(-1, 2)
        if not np.isfinite(points).all():
            raise ValueError("obstacle points must be finite (drop invalid depth before tracking)")
        if self._time_s is not None and time_s <= self._time_s:
            raise ValueError(f"frames must come in time order: {time_s} s after {self._time_s} s")
        p = self.params
        world = (odom_T_base or Pose2D.identity()).apply(points) if len(points) else points
        clusters = [c for c in cluster_points(world, p.cluster_cell_m, p.min_points)
                    if np.ptp(c, axis=0).max() <= p.max_extent_m]
        centroids = np.array([c.mean(axis=0) for c in clusters]).reshape(-1, 2)
        if self._time_s is not None:
            self._predict(time_s - self._time_s)
        self._time_s = time_s
        matched = self._associate(centroids)
        r = self._measurement_covariance
        for track_index, cluster_index in matched.items():
            track = self._tracks[track_index]
            innovation = centroids[cluster_index] - _H @ track.state
            s = _H @ track.covariance @ _H.T + r
            gain = track.covariance @ _H.T @ np.linalg.inv(s)
            track.state = track.state + gain @ innovation
            track.covariance = (np.eye(4) - gain @ _H) @ track.covariance
            track.updates, track.missed = track.updates + 1, 0
        for k, track in enumerate(self._tracks):
            if k not in matched:
                track.missed += 1
        self._tracks = [t for t in self._tracks if t.missed <= p.max_missed]
        for k in sorted(set(range(len(centroids))) - set(matched.values())):
            covariance = np.diag([p.centroid_sigma_m ** 2] * 2 + [p.initial_speed_sigma_mps ** 2] * 2)
            self._tracks.append(_Track(self._next_id, np.r_[centroids[k], 0.0, 0.0], covariance))
            self._next_id += 1
        return tuple(self._public(t) for t in self._tracks)

    @property
    def _measurement_covariance(self) -> np.ndarray:
        """(2, 2) covariance of a measured centroid (m²)."""
        return np.eye(2) * self.params.centroid_sigma_m ** 2

    def _predict(self, dt_s: float) -> None:
        f, q = constant_velocity_model(dt_s, self.params.accel_sigma_mps2)
        for track in self._tracks:
            track.state = f @ track.state
            track.covariance = f @ track.covariance @ f.T + q

    def _associate(self, centroids: np.ndarray) -> dict[int, int]:
        """{track index: cluster index} of the gated minimum-cost assignment."""
        if not self._tracks or len(centroids) == 0:
            return {}
        p = self.params
        r = self._measurement_covariance
        cost = np.empty((len(self._tracks), len(centroids)))
        euclidean = np.empty_like(cost)
        for i, track in enumerate(self._tracks):
            delta = centroids - _H @ track.state
            s_inv = np.linalg.inv(_H @ track.covariance @ _H.T + r)
            cost[i] = np.sqrt(np.einsum("ni,ij,nj->n", delta, s_inv, delta))
            euclidean[i] = np.linalg.norm(delta, axis=1)
        allowed = (cost <= p.gate_sigmas) & (euclidean <= p.gate_m)
        rows, cols = linear_sum_assignment(np.where(allowed, cost, 1e9))
        return {int(i): int(j) for i, j in zip(rows, cols) if allowed[i, j]}

    def _public(self, track: _Track) -> TrackedObstacle:
        p = self.params
        velocity = track.state[2:].copy()
        speed = float(np.hypot(*velocity))
        # the speed's standard deviation along the estimated direction of motion
        direction = velocity / speed if speed > 0 else np.array([1.0, 0.0])
        speed_sigma = float(np.sqrt(direction @ track.covariance[2:, 2:] @ direction))
        moving = (track.updates >= p.min_updates and speed > p.moving_speed_mps
                  and speed > p.moving_sigmas * speed_sigma)
        return TrackedObstacle(track.track_id, track.state[:2].copy(), velocity, track.covariance.copy(),
                               track.updates, track.missed, moving)
