import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egonav.geometry import (
    CameraMount,
    GridSpec,
    PinholeCamera,
    Pose2D,
    depth_to_points_base,
    relative_poses,
    wrap_angle,
)

coord = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
poses = st.builds(Pose2D, coord, coord, angle)


def assert_pose_close(a: Pose2D, b: Pose2D, tol: float = 1e-9) -> None:
    assert a.x == pytest.approx(b.x, abs=tol)
    assert a.y == pytest.approx(b.y, abs=tol)
    assert abs(wrap_angle(a.yaw - b.yaw)) < tol


@given(poses)
def test_inverse_composed_with_pose_is_identity(p):
    assert_pose_close(p.inverse() @ p, Pose2D.identity(), 1e-7)
    assert_pose_close(p @ p.inverse(), Pose2D.identity(), 1e-7)


@given(poses, poses, poses)
def test_composition_is_associative(a, b, c):
    assert_pose_close((a @ b) @ c, a @ (b @ c), 1e-6)


@given(poses, st.lists(st.tuples(coord, coord), min_size=1, max_size=5))
def test_apply_matches_matrix_and_round_trips(p, pts):
    pts = np.array(pts)
    out = p.apply(pts)
    homog = np.c_[pts, np.ones(len(pts))] @ p.matrix().T
    np.testing.assert_allclose(out, homog[:, :2], atol=1e-9)
    np.testing.assert_allclose(p.inverse().apply(out), pts, atol=1e-7)


def test_yaw_is_wrapped_and_rotation_is_ccw():
    p = Pose2D(1.0, 2.0, 3 * math.pi / 2)
    assert p.yaw == pytest.approx(-math.pi / 2)
    # base x axis of a robot facing +y (yaw 90°) points along world +y
    np.testing.assert_allclose(Pose2D(0, 0, math.pi / 2).apply([1.0, 0.0]), [0.0, 1.0], atol=1e-12)


def test_non_finite_pose_is_rejected():
    with pytest.raises(ValueError, match="finite"):
        Pose2D(float("nan"), 0.0, 0.0)


@settings(max_examples=50)
@given(st.lists(st.tuples(poses, poses), min_size=1, max_size=4))
def test_relative_poses_matches_scalar_composition(pairs):
    a = np.array([p.as_array() for p, _ in pairs])
    b = np.array([q.as_array() for _, q in pairs])
    rel = relative_poses(a, b)
    for row, (p, q) in zip(rel, pairs):
        assert_pose_close(Pose2D.from_array(row), p.inverse() @ q, 1e-6)


def test_camera_from_fov_hand_values():
    cam = PinholeCamera.from_fov(320, 240, 90.0)
    assert cam.fx == pytest.approx(160.0)  # tan(45°) = 1
    assert (cam.cx, cam.cy) == (159.5, 119.5)
    assert math.degrees(cam.hfov_rad) == pytest.approx(90.0)
    with pytest.raises(ValueError, match="hfov_deg"):
        PinholeCamera.from_fov(320, 240, 180.0)


def test_project_inverts_unproject():
    cam = PinholeCamera.from_fov(64, 48, 90.0)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 5.0, (48, 64)).astype(np.float32)
    pts = cam.unproject(depth).reshape(-1, 3)
    uv = cam.project(pts)
    vv, uu = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(uv, np.c_[uu.ravel(), vv.ravel()], atol=1e-3)


def test_unproject_checks_shape():
    with pytest.raises(ValueError, match="camera expects"):
        PinholeCamera.from_fov(64, 48, 90.0).unproject(np.ones((48, 63)))


def test_level_camera_centre_ray_points_forward():
    cam = PinholeCamera.from_fov(65, 49, 90.0)  # odd size: a pixel sits on the optical axis
    depth = np.full((49, 65), 2.0, dtype=np.float32)
    pts = depth_to_points_base(depth, cam, CameraMount(height_m=0.88))
    np.testing.assert_allclose(pts[24, 32], [2.0, 0.0, 0.88], atol=1e-6)
    # left of the image is +y (left) in the base frame; the top row is above the camera
    assert pts[24, 0, 1] > 0 and pts[0, 32, 2] > 0.88


def test_pitched_camera_sees_floor_at_height_zero():
    pitch = 30.0
    mount = CameraMount(height_m=1.0, pitch_down_deg=pitch)
    cam = PinholeCamera.from_fov(65, 49, 90.0)
    # the optical axis hits the floor at range 1/sin(30°) = 2 m, planar depth 2 m along the axis
    depth = np.full((49, 65), np.nan, dtype=np.float32)
    depth[24, 32] = 2.0
    pts = depth_to_points_base(depth, cam, mount)
    np.testing.assert_allclose(pts[24, 32], [2.0 * math.cos(math.radians(pitch)), 0.0, 0.0], atol=1e-6)
    assert np.isnan(pts[0, 0]).all()


@given(st.floats(-20, 20), st.floats(-20, 20))
def test_grid_cell_round_trip(x, y):
    grid = GridSpec(-5.0, -3.0, 0.05, 200, 120)
    ij = grid.cell_of(np.array([x, y]))
    centre = grid.centre_of(ij)
    assert np.all(np.abs(centre - [x, y]) <= 0.025 + 1e-9)
    np.testing.assert_array_equal(grid.cell_of(centre), ij)


def test_grid_covering_and_contains():
    grid = GridSpec.covering(0.0, 4.0, -2.0, 2.0, 0.05)
    assert grid.shape == (80, 80)
    assert grid.contains(np.array([[0, 0], [79, 79]])).all()
    assert not grid.contains(np.array([[80, 0], [0, -1]])).any()
    with pytest.raises(ValueError, match="resolution"):
        GridSpec(0, 0, 0.0, 1, 1)
