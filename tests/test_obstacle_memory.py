"""The planner's short-term obstacle memory: what it recalls, in which frame, and what it forgets.

Most tests see a point once and switch the static rule off (``memory_static_s=0``); the last ones test it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from egonav.geometry import CameraMount, PinholeCamera, Pose2D
from egonav.planner import PlannerConfig
from egonav.planner.memory import ObstacleMemory

CAMERA = PinholeCamera.from_fov(32, 24, 90.0)
MOUNT = CameraMount(height_m=0.88, pitch_down_deg=20.0)
POINT = np.array([[0.8, 0.0, 0.3]], dtype=np.float32)  # 0.8 m ahead, 0.3 m high: in view of the mount above
EMPTY = np.zeros((0, 3), dtype=np.float32)


def _depth(value: float) -> np.ndarray:
    return np.full((CAMERA.height, CAMERA.width), value, dtype=np.float32)


def _pixel_depth(point_base: np.ndarray) -> tuple[int, int, float]:
    """(row, column, planar depth) of a base-frame point in CAMERA."""
    optical = (point_base - MOUNT.base_t_optical()) @ MOUNT.base_R_optical()
    u, v = CAMERA.project(optical[None])[0]
    return int(round(v)), int(round(u)), float(optical[2])


def _remember(memory: ObstacleMemory, cloud=POINT) -> None:
    memory.merge(cloud, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 0.0)


def test_point_in_view_projects_into_the_image():
    row, column, depth = _pixel_depth(POINT[0])
    assert 0 <= row < CAMERA.height and 0 <= column < CAMERA.width and depth > 0


def test_without_memory_the_cloud_is_the_frames_own():
    memory = ObstacleMemory(PlannerConfig(memory_s=0.0))
    _remember(memory)
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D(0.0, 0.0, math.pi / 2), 1.0)
    assert merged.shape == (0, 3) and memory.size == 0


def test_a_point_beside_the_robot_after_a_left_turn_is_recalled_on_its_right():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory)
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D(0.0, 0.0, math.pi / 2), 1.0)
    np.testing.assert_allclose(merged, [[0.0, -0.8, 0.3]], atol=1e-6)  # 90° left: what was ahead is on the right


def test_a_point_is_recalled_relative_to_the_robot_after_it_drove_on():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory, np.array([[0.5, 0.6, 0.3]], dtype=np.float32))
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D(0.5, 0.0, 0.0), 1.0)
    np.testing.assert_allclose(merged, [[0.0, 0.6, 0.3]], atol=1e-6)  # now straight beside it, out of view


def test_the_frame_that_sees_through_a_point_forgets_it():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory)
    row, column, depth = _pixel_depth(POINT[0])
    frame = _depth(np.nan)
    frame[row, column] = depth + 1.0  # the camera sees the floor or a wall beyond where the point was
    merged = memory.merge(EMPTY, frame, CAMERA, MOUNT, Pose2D.identity(), 0.2)
    assert merged.shape == (0, 3) and memory.size == 0


def test_a_point_hidden_behind_a_nearer_surface_is_kept():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory)
    row, column, depth = _pixel_depth(POINT[0])
    frame = _depth(np.nan)
    frame[row, column] = depth - 0.5
    merged = memory.merge(EMPTY, frame, CAMERA, MOUNT, Pose2D.identity(), 0.2)
    np.testing.assert_allclose(merged, POINT)


def test_a_pixel_without_valid_depth_keeps_the_point():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory)
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 0.2)
    np.testing.assert_allclose(merged, POINT)


@pytest.mark.parametrize("age_s, kept", [(10.0, True), (10.01, False)])
def test_a_point_is_kept_for_memory_s_since_it_was_last_seen(age_s, kept):
    memory = ObstacleMemory(PlannerConfig(memory_s=10.0, memory_static_s=0.0))
    _remember(memory)
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D(0.0, 0.0, math.pi), age_s)
    assert len(merged) == int(kept)


@pytest.mark.parametrize("backed_m, kept", [(0.15, True), (0.25, False)])
def test_only_points_within_memory_range_m_are_recalled(backed_m, kept):
    memory = ObstacleMemory(PlannerConfig(memory_range_m=1.0, memory_static_s=0.0))
    _remember(memory)
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D(-backed_m, 0.0, 0.0), 1.0)
    assert len(merged) == int(kept)  # 0.95 m ahead now, or 1.05 m


def test_the_current_cloud_comes_first_and_is_remembered_with_its_time():
    memory = ObstacleMemory(PlannerConfig(memory_s=1.0, memory_static_s=0.0))
    _remember(memory)
    new = np.array([[0.2, 0.5, 0.4]], dtype=np.float32)
    merged = memory.merge(new, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 0.5)
    np.testing.assert_allclose(merged, np.concatenate([new, POINT]))
    later = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 1.4)
    np.testing.assert_allclose(later, new)  # the first point is 1.4 s old, the second 0.9 s


def test_reset_forgets_everything():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.0))
    _remember(memory)
    memory.reset()
    assert memory.size == 0


def _seen_at(memory: ObstacleMemory, xy_by_time: dict[float, tuple[float, float]]) -> None:
    """The camera sees one obstacle point at each time (s) at the given base-frame place (robot at rest)."""
    for time_s, (x, y) in xy_by_time.items():
        memory.merge(np.array([[x, y, 0.3]], dtype=np.float32), _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(),
                     time_s)


def test_a_point_seen_once_is_not_recalled_by_the_static_rule():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.6))
    _seen_at(memory, {0.0: (0.8, 0.0)})
    assert len(memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 0.2)) == 0
    assert memory.size == 1  # remembered, not recalled: a later sight in its cell can confirm it
    np.testing.assert_allclose(memory.unrecalled, [[0.8, 0.0, 0.3]])  # and kept clear of when reversing


@pytest.mark.parametrize("last_s, recalled", [(0.6, True), (0.4, False)])
def test_a_point_is_recalled_once_its_cell_was_seen_over_memory_static_s(last_s, recalled):
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.6))
    _seen_at(memory, {0.0: (0.8, 0.0), last_s: (0.81, 0.01)})  # the same 5 cm cell
    merged = memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 1.0)
    assert len(merged) == (2 if recalled else 0)


def test_the_trail_of_a_walker_is_not_recalled():
    memory = ObstacleMemory(PlannerConfig(memory_static_s=0.6))
    _seen_at(memory, {0.2 * k: (0.8, -0.3 + 0.1 * k) for k in range(6)})  # 0.5 m/s across the view
    assert len(memory.merge(EMPTY, _depth(np.nan), CAMERA, MOUNT, Pose2D.identity(), 1.2)) == 0
