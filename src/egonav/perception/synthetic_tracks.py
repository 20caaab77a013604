"""Synthetic depth observations of walking people with known motion, for testing and measuring the
moving-obstacle tracker (:mod:`egonav.perception.moving`).

A person is a disc of radius ``radius_m`` whose visible outline (the half facing the camera) is sampled
every 5 cm, as the obstacle cells of the bird's-eye grid outline it; the robot drives straight along the
odometry frame's x axis with exact odometry. No occlusion and no field-of-view limit are modelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egonav.geometry import Pose2D

__all__ = ["TrackFrame", "disc_surface_points", "walking_person_frames"]


@dataclass(frozen=True, eq=False)
class TrackFrame:
    """One cycle: obstacle ``points`` (N, 2) in the base frame (m), ``time_s``, the robot's ``odom_T_base``,
    and the person's true centre (2,) in the odometry frame."""

    points: np.ndarray
    time_s: float
    odom_T_base: Pose2D
    true_centre: np.ndarray


def disc_surface_points(centre: np.ndarray, radius_m: float, viewpoint: np.ndarray, spacing_m: float = 0.05
                        ) -> np.ndarray:
    """(N, 2) points every ``spacing_m`` along the half of a circle (a person's or a post's outline) that
    faces ``viewpoint``: what a depth camera at the viewpoint sees of a round obstacle (same frame, m)."""
    centre, viewpoint = np.asarray(centre, dtype=float), np.asarray(viewpoint, dtype=float)
    facing = np.arctan2(*(viewpoint - centre)[::-1])
    count = max(2, int(np.ceil(np.pi * radius_m / spacing_m)))
    angles = facing + np.linspace(-np.pi / 2, np.pi / 2, count)
    return centre + radius_m * np.column_stack([np.cos(angles), np.sin(angles)])


def walking_person_frames(start: np.ndarray, velocity: np.ndarray, frames: int, dt_s: float = 0.2, *,
                          radius_m: float = 0.25, robot_speed_mps: float = 0.0, point_noise_m: float = 0.0,
                          rng: np.random.Generator | None = None) -> list[TrackFrame]:
    """``frames`` cycles ``dt_s`` apart of a person walking from ``start`` at constant ``velocity`` (odometry
    frame, m and m/s) seen by a robot starting at the origin and driving along x at ``robot_speed_mps``;
    Gaussian noise of ``point_noise_m`` per axis on every point."""
    rng = rng if rng is not None else np.random.default_rng(0)
    out = []
    for k in range(frames):
        t = k * dt_s
        robot = Pose2D(robot_speed_mps * t, 0.0, 0.0)
        centre = np.asarray(start, dtype=float) + np.asarray(velocity, dtype=float) * t
        outline = disc_surface_points(centre, radius_m, robot.as_array()[:2])
        points = robot.inverse().apply(outline) + rng.normal(0.0, point_noise_m, outline.shape)
        out.append(TrackFrame(points, t, robot, centre))
    return out
