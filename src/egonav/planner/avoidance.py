"""Velocity-aware avoidance of people (``avoidance.enabled``, the ``egonav+avoid`` preset).

The paper's planner reacts to the current depth frame only. With avoidance on, every cycle:

1. **People**: the obstacle cells of the bird's-eye grid go through the moving-obstacle tracker
   (:mod:`egonav.perception.moving`) in the odometry frame; a track flagged moving for ``person_cycles``
   cycles in a row is a *person* until it has not moved for ``person_memory_s`` (a person who stops to let
   the robot pass is still one; a chair that seemed to move for a frame while the robot turned is not), and
   is handed to the planner in the base frame with its velocity and the standard deviations of both
   (:class:`People`), also while the tracker predicts it through a few cycles unseen (it walked out of the
   view or came too close to the camera).
2. **Time-indexed path check** (:func:`paths_crossed`): a library path is also blocked where, at the time
   the robot reaches one of its samples (arc length / the plan's speed V, within ±``time_slack_s``, up to
   ``horizon_s``), a person's predicted disc (constant velocity; radius ``person_radius_m`` plus the
   robot's path clearance plus ``uncertainty_sigmas`` × the position's standard deviation grown with the
   velocity's over the lead time) covers it. So the planner takes a path that passes behind a crossing
   person or yields to the side.
3. **Waiting**: when every path is blocked and a person is in the way (nearer than ``wait_range_m`` and
   within the view), the robot stands still instead of turning to escape (``wait``), for at most
   ``wait_timeout_s``: a crossing person clears, one who stands still is waited for.
4. **Backing away**: a person closing in on the robot (closing speed above ``closing_speed_mps``, gap below
   ``back_away_gap_m`` within ``closing_horizon_s``) makes it reverse at ``back_away_speed_mps``, only over
   ground it has just driven forward (its odometry trail, :mod:`egonav.planner.trail`) and at most
   ``back_away_max_m`` per encounter: the camera looks forward, the way back is known free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.geometry import Pose2D
from egonav.params import StageConfig, param
from egonav.perception.moving import MovingObstacleTracker, TrackedObstacle, obstacle_points
from egonav.planner.trail import Trail

__all__ = ["AvoidanceConfig", "People", "PeopleAwareness", "paths_crossed", "people_in_base"]


@dataclass(frozen=True)
class AvoidanceConfig(StageConfig):
    """Tracking people and planning against their predicted positions (module docstring)."""

    enabled: bool = param(False, doc="track moving obstacles and plan against their predicted positions, wait, "
                          "yield and back away (egonav+avoid); off: the paper's reactive planner",
                          source="DESIGN.md presets (the paper's future work)")
    horizon_s: float = param(3.0, doc="path samples the robot reaches later than this are not checked against "
                             "people", unit="s", source="our choice (a 3 m path at 1 m/s)", lo=0.0, hi=30.0)
    time_slack_s: float = param(0.5, doc="a person blocks a sample if it is there within ± this of the time the "
                                "robot arrives (the speed profile is not exact)", unit="s", source="our choice",
                                lo=0.0, hi=10.0)
    sample_spacing_m: float = param(0.1, doc="path samples this far apart are checked against people", unit="m",
                                    source="our choice (below a person's radius)", lo=0.01, hi=1.0)
    person_radius_m: float = param(0.3, doc="a person's extent around its tracked centre (the centroid of the "
                                   "visible surface lies in front of the body's centre)", unit="m",
                                   source="our choice (0.25 m shoulder radius + 0.05)", lo=0.0, hi=2.0)
    uncertainty_sigmas: float = param(1.0, doc="the person's disc grows by this many standard deviations of its "
                                      "predicted position", source="our choice", lo=0.0, hi=10.0)
    person_cycles: int = param(3, doc="a track flagged moving this many cycles in a row is a person",
                               source="our choice (0.6 s at 5 Hz)", lo=1, hi=100)
    person_memory_s: float = param(5.0, doc="a person stays one this long after it last moved", unit="s",
                                   source="our choice", lo=0.0, hi=600.0)
    wait_range_m: float = param(1.5, doc="wait (rather than turn to escape) when every path is blocked and a "
                                "person is nearer than this in view", unit="m", source="our choice", lo=0.0, hi=10.0)
    wait_timeout_s: float = param(10.0, doc="longest wait for a person in the way before the robot counts as stuck",
                                  unit="s", source="our choice", lo=0.0, hi=600.0)
    closing_speed_mps: float = param(0.2, doc="a person approaching the robot faster than this is closing in",
                                     unit="m/s", source="our choice", lo=0.0, hi=5.0)
    closing_horizon_s: float = param(2.0, doc="look-ahead of the closing-in test", unit="s", source="our choice",
                                     lo=0.0, hi=10.0)
    back_away_gap_m: float = param(0.5, doc="back away when a closing person's predicted gap to the robot falls "
                                   "below this", unit="m", source="our choice", lo=0.0, hi=5.0)
    back_away_speed_mps: float = param(0.2, doc="reverse speed while backing away", unit="m/s",
                                       source="our choice (within the LoCoBot-class base's 0.3 m/s)", lo=0.01, hi=2.0)
    back_away_max_m: float = param(0.6, doc="longest reverse per encounter", unit="m", source="our choice",
                                   lo=0.0, hi=5.0)


@dataclass(frozen=True, eq=False)
class People:
    """Tracked people in the base frame: ``position``, ``velocity`` (M, 2; m, m/s), the root-mean-square
    standard deviations ``position_sigma_m`` and ``velocity_sigma_mps`` (M,), and their ``track_id`` (M,)."""

    position: np.ndarray
    velocity: np.ndarray
    position_sigma_m: np.ndarray
    velocity_sigma_mps: np.ndarray
    track_id: np.ndarray

    def __len__(self) -> int:
        return len(self.position)


def people_in_base(tracks: tuple[TrackedObstacle, ...], odom_T_base: Pose2D) -> People:
    """The tracks (odometry frame) seen from the robot at ``odom_T_base``."""
    base_T_odom = odom_T_base.inverse()
    c, s = math.cos(base_T_odom.yaw), math.sin(base_T_odom.yaw)
    rotation = np.array([[c, -s], [s, c]])
    positions = np.array([t.position for t in tracks]).reshape(-1, 2)
    velocities = np.array([t.velocity for t in tracks]).reshape(-1, 2)
    return People(base_T_odom.apply(positions) if len(tracks) else positions, velocities @ rotation.T,
                  np.array([t.position_sigma_m for t in tracks]), np.array([t.velocity_sigma_mps for t in tracks]),
                  np.array([t.track_id for t in tracks], dtype=int))


def paths_crossed(samples: np.ndarray, arc_m: np.ndarray, people: People, speed_mps: float, clearance_m: float,
                  config: AvoidanceConfig) -> np.ndarray:
    """(P,) whether a person's predicted disc covers a sample of each path (P, K, 2; base frame, m; ``arc_m``
    (P, K) its arc length from the robot) when the robot, driving at ``speed_mps``, passes it (module
    docstring, step 2)."""
    if len(people) == 0 or speed_mps <= 0:
        return np.zeros(len(samples), dtype=bool)
    spacing = float(arc_m[0, 1]) if samples.shape[1] > 1 else 1.0
    every = max(1, int(round(config.sample_spacing_m / max(spacing, 1e-9))))
    points, arc = samples[:, ::every], arc_m[:, ::every]
    arrival = arc / speed_mps
    near_term = arrival <= config.horizon_s
    crossed = np.zeros(len(samples), dtype=bool)
    for k in range(len(people)):
        # the person's positions over the time window around each sample's arrival: a segment per sample
        start = np.clip(arrival - config.time_slack_s, 0.0, None)
        end = arrival + config.time_slack_s
        p, v = people.position[k], people.velocity[k]
        a = p + start[..., None] * v
        b = p + end[..., None] * v
        ab = b - a
        length2 = np.einsum("pki,pki->pk", ab, ab)
        u = np.clip(np.einsum("pki,pki->pk", points - a, ab) / np.maximum(length2, 1e-12), 0.0, 1.0)
        distance = np.linalg.norm(points - (a + u[..., None] * ab), axis=-1)
        lead = start + u * (end - start)
        sigma = np.sqrt(people.position_sigma_m[k] ** 2 + (people.velocity_sigma_mps[k] * lead) ** 2)
        reach = config.person_radius_m + clearance_m + config.uncertainty_sigmas * sigma
        crossed |= ((distance < reach) & near_term).any(axis=1)
    return crossed


class PeopleAwareness:
    """The per-episode state of avoidance: the tracker, which tracks are people, and how far the robot has
    backed away in the current encounter, along ``trail`` (the agent's odometry trail, which the agent keeps)."""

    def __init__(self, config: AvoidanceConfig, robot_radius_m: float, trail: Trail) -> None:
        self.config, self.robot_radius_m, self.trail = config, robot_radius_m, trail
        self.tracker = MovingObstacleTracker()
        self.reset()

    def reset(self) -> None:
        self.tracker.reset()
        self._moving_cycles: dict[int, int] = {}  # track id → cycles in a row flagged moving
        self._person_until_s: dict[int, float] = {}  # track id → time until which it counts as a person
        self._back_from: Pose2D | None = None  # where the current encounter's backing away began

    def observe(self, grid, time_s: float, odom_T_base: Pose2D) -> People:
        """Track the grid's obstacle cells seen at ``time_s`` with the robot at ``odom_T_base`` (odometry frame)
        and return the people among the tracks, in the base frame."""
        c = self.config
        tracks = self.tracker.update(obstacle_points(grid), time_s, odom_T_base)
        live = {t.track_id for t in tracks}
        self._moving_cycles = {t.track_id: self._moving_cycles.get(t.track_id, 0) + 1 for t in tracks if t.moving}
        for track_id, cycles in self._moving_cycles.items():
            if cycles >= c.person_cycles:
                self._person_until_s[track_id] = time_s + c.person_memory_s
        self._person_until_s = {k: until for k, until in self._person_until_s.items() if k in live and until >= time_s}
        people = tuple(t for t in tracks if t.track_id in self._person_until_s)  # unseen ones as predicted
        return people_in_base(people, odom_T_base)

    def drove(self, v_mps: float) -> None:
        """A cycle commanded ``v_mps``: driving forward ends the encounter's backing away."""
        if v_mps > 0:
            self._back_from = None

    def in_the_way(self, people: People, half_view_rad: float) -> bool:
        """Whether a person stands or walks nearer than ``wait_range_m`` in front (inside ±``half_view_rad``)."""
        if len(people) == 0:
            return False
        distance = np.hypot(*people.position.T)
        bearing = np.abs(np.arctan2(people.position[:, 1], people.position[:, 0]))
        return bool(((distance < self.config.wait_range_m) & (bearing <= half_view_rad)).any())

    def closing_in(self, people: People) -> bool:
        """Whether a person approaches the robot (closing speed above ``closing_speed_mps``) and will come
        within ``back_away_gap_m`` of gap in the next ``closing_horizon_s`` (closest approach at constant
        velocity, the robot standing)."""
        c = self.config
        if len(people) == 0:
            return False
        p, v = people.position, people.velocity
        distance = np.maximum(np.hypot(*p.T), 1e-9)
        closing = -np.einsum("mi,mi->m", p, v) / distance
        t_closest = np.clip(-np.einsum("mi,mi->m", p, v) / np.maximum(np.einsum("mi,mi->m", v, v), 1e-12), 0.0,
                            c.closing_horizon_s)
        gap = np.hypot(*(p + v * t_closest[:, None]).T) - c.person_radius_m - self.robot_radius_m
        return bool(((closing > c.closing_speed_mps) & (gap < c.back_away_gap_m)).any())

    def back_away_room_m(self, odom_T_base: Pose2D, obstacles: np.ndarray) -> float:
        """How much farther the robot may reverse now: along its trail, clear of ``obstacles`` (base-frame
        points, m), within this encounter's allowance."""
        if self._back_from is None:
            self._back_from = odom_T_base
        backed_m = math.hypot(odom_T_base.x - self._back_from.x, odom_T_base.y - self._back_from.y)
        return self.trail.room_behind_m(odom_T_base, self.config.back_away_max_m - backed_m, obstacles)
