import numpy as np
import pytest

from egonav.geometry import CameraMount, PinholeCamera
from egonav.perception import PerceptionConfig
from egonav.perception.ground_plane import GroundPlaneSegmenter, fit_floor_plane

CAMERA = PinholeCamera.from_fov(64, 48, 90.0)
MOUNT = CameraMount(height_m=0.88, pitch_down_deg=20.0)


def _floor_depth(camera=CAMERA, mount=MOUNT):
    """Planar depth of a flat floor z = 0 seen by the mounted camera (NaN above the horizon)."""
    from egonav.geometry import pixel_rays_base

    rays = pixel_rays_base(camera, mount).reshape(camera.height, camera.width, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = -mount.height_m / rays[..., 2]
    return np.where(depth > 0, depth, np.nan).astype(np.float32)


def test_flat_floor_is_traversable_and_an_obstacle_is_not():
    depth = _floor_depth()
    depth[20:30, 28:36] = np.minimum(depth[20:30, 28:36], 1.2)  # a box face 1.2 m ahead
    seg = GroundPlaneSegmenter(CAMERA, MOUNT).segment(np.zeros((48, 64, 3), np.uint8), depth)
    floor_rows = np.isfinite(depth[:, 0])
    assert seg.traversable[40:, :].all()  # near floor
    assert not seg.traversable[22:28, 30:34].any()  # the box face
    assert seg.confidence.dtype == np.float32 and 0.0 <= seg.confidence.min() and seg.confidence.max() <= 1.0
    assert (seg.traversable == (seg.confidence >= 0.5)).all()
    assert floor_rows.sum() > 10


def test_plane_fit_recovers_a_tilted_floor():
    rng = np.random.default_rng(0)
    xy = rng.uniform([0.5, -2], [4, 2], (2000, 2))
    z = 0.02 * xy[:, 0] - 0.01 * xy[:, 1] + 0.03 + rng.normal(0, 0.003, 2000)
    plane = fit_floor_plane(np.column_stack([xy, z]), PerceptionConfig(), rng)
    np.testing.assert_allclose(plane, [0.02, -0.01, 0.03], atol=3e-3)


def test_least_squares_plane_hand_values():
    from egonav.perception.ground_plane import _least_squares_plane

    # z = 0.1 x − 0.2 y + 0.3 exactly at four corners of a unit square: the fit is exact
    corners = np.array([[0, 0, 0.3], [1, 0, 0.4], [0, 1, 0.1], [1, 1, 0.2]], float)
    np.testing.assert_allclose(_least_squares_plane(corners), [0.1, -0.2, 0.3], atol=1e-12)
    # two points off the plane z = 0 by ±0.1 average out: z = 0 at the same x, y
    np.testing.assert_allclose(_least_squares_plane(np.array([[0, 0, 0.1], [0, 0, -0.1], [1, 0, 0], [0, 1, 0]],
                                                             float)), [0, 0, 0], atol=1e-12)
    assert _least_squares_plane(np.array([[0, 0, 1.0], [1, 1, 1.0], [2, 2, 1.0]])).tolist() == [0, 0, 0]  # a line


def test_point_components_are_the_back_projected_points():
    import math

    from egonav.geometry import point_components

    camera = PinholeCamera.from_fov(65, 49, 90.0)  # odd size: a pixel sits on the optical axis
    depth = np.full((49, 65), np.nan, np.float32)
    depth[24, 32] = 2.0
    x, y, z = point_components(depth, camera, MOUNT)  # 0.88 m up, pitched 20° down
    pitch = math.radians(20.0)
    np.testing.assert_allclose([x[24, 32], y[24, 32], z[24, 32]],
                               [2.0 * math.cos(pitch), 0.0, 0.88 - 2.0 * math.sin(pitch)], atol=1e-6)
    assert np.isnan(x[0, 0]) and np.isnan(z[0, 0]) and x.shape == y.shape == (49, 65)


@pytest.mark.parametrize("what", ["all NaN", "no floor"])
def test_no_floor_gives_an_empty_mask_not_an_error(what):
    depth = np.full((48, 64), np.nan, np.float32) if what == "all NaN" else np.full((48, 64), 0.5, np.float32)
    seg = GroundPlaneSegmenter(CAMERA, MOUNT).segment(np.zeros((48, 64, 3), np.uint8), depth)
    assert not seg.traversable.any()


def test_bad_shapes_are_named():
    seg = GroundPlaneSegmenter(CAMERA, MOUNT)
    with pytest.raises(ValueError, match="depth must be an H×W float array"):
        seg.segment(np.zeros((48, 64, 3), np.uint8), np.zeros((10, 10), np.float32))
    with pytest.raises(ValueError, match="rgb must be an H×W×3 uint8"):
        seg.segment(np.zeros((48, 64), np.uint8), np.zeros((48, 64), np.float32))


def test_onnx_segmenter_runs_a_users_model(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    import warnings

    from egonav.perception.onnx_segmenter import OnnxSegmenter

    class NearIsFloor(torch.nn.Module):
        """Two classes: 1 ('floor') where depth < 2 m, else 0."""

        def forward(self, rgb, depth):
            floor = 10.0 * (2.0 - depth)
            return torch.cat([torch.zeros_like(floor), floor], dim=1)

    path = tmp_path / "seg.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(NearIsFloor(), (torch.zeros(1, 3, 24, 32), torch.zeros(1, 1, 24, 32)), str(path),
                          input_names=["rgb", "depth"], output_names=["logits"], dynamo=False, opset_version=17)
    depth = np.full((48, 64), 3.0, np.float32)
    depth[30:] = 1.0
    seg = OnnxSegmenter(path, traversable_classes=[1]).segment(np.zeros((48, 64, 3), np.uint8), depth)
    assert seg.traversable[40:].all() and not seg.traversable[:20].any()
    assert seg.classes.shape == (48, 64)
    with pytest.raises(ValueError, match="outside the model's 2 classes"):
        OnnxSegmenter(path, traversable_classes=[5]).segment(np.zeros((48, 64, 3), np.uint8), depth)


def test_cli_segment_writes_mask_and_confidence(tmp_path):
    from click.testing import CliRunner
    from PIL import Image

    from egonav.cli import main

    depth = _floor_depth()
    np.save(tmp_path / "d.npy", depth)
    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "rgb.png")
    result = CliRunner().invoke(main, ["segment", "--rgb", str(tmp_path / "rgb.png"), "--depth", str(tmp_path / "d.npy"),
                                       "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    mask = np.load(tmp_path / "out" / "traversable.npy")
    assert mask.shape == (48, 64) and mask[40:].all()
    assert (tmp_path / "out" / "confidence.png").exists()
    np.save(tmp_path / "bad.npy", np.zeros((10, 10), np.float32))
    bad = CliRunner().invoke(main, ["segment", "--rgb", str(tmp_path / "rgb.png"), "--depth", str(tmp_path / "bad.npy"),
                                    "--out", str(tmp_path / "o2")])
    assert bad.exit_code == 2 and "depth is 10×10, the image 64×48" in bad.output
