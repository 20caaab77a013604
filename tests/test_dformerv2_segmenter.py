"""The DFormerv2 segmenter: official input encoding, torch and onnxruntime paths, bad input."""

import numpy as np
import pytest

from egonav.perception.dformerv2_segmenter import DFormerV2Segmenter, encode_depth, encode_rgb


def test_depth_encoding_hand_values():
    depth = np.array([[1.0, 2.0, 3.0]], dtype=np.float32)  # min, middle, max
    x = encode_depth(depth)
    assert x.shape == (1, 3, 1, 3) and np.array_equal(x[0, 0], x[0, 2])
    # 0 → black; 0.5 → Greys_r 0.588 → 150/255; 1 → white; then (x − 0.48)/0.28
    np.testing.assert_allclose(x[0, 0, 0], [(0 - 0.48) / 0.28, (150 / 255 - 0.48) / 0.28, (1 - 0.48) / 0.28], atol=1e-6)


def test_depth_holes_take_the_nearest_valid_value():
    depth = np.array([[1.0, np.nan, 3.0, 3.0]], dtype=np.float32)
    x = encode_depth(depth)[0, 0, 0]
    assert x[1] == x[0]  # the hole beside 1 m is filled with 1 m (its nearest valid pixel)
    assert np.isfinite(encode_depth(np.zeros((2, 2), np.float32))).all()  # no valid depth: black, no NaN


def test_rgb_encoding_reverses_channels_for_bgr_checkpoints():
    rgb = np.zeros((1, 1, 3), np.uint8)
    rgb[..., 0] = 255  # pure red
    bgr = encode_rgb(rgb, bgr=True)[0, :, 0, 0]
    as_rgb = encode_rgb(rgb, bgr=False)[0, :, 0, 0]
    assert as_rgb[0] == pytest.approx((1 - 0.485) / 0.229) and bgr[2] == pytest.approx((1 - 0.406) / 0.225)
    assert bgr[0] == pytest.approx(-0.485 / 0.229)  # channel 0 of a BGR input is blue: 0, normalised by position


def _constant_runner(classes: int, floor_logit: float):
    def run(rgb, depth):
        logits = np.zeros((1, classes, rgb.shape[2] // 8, rgb.shape[3] // 8), np.float32)
        logits[0, 1] = floor_logit
        return logits
    return run


def test_confidence_is_the_softmax_mass_of_the_traversable_classes():
    seg = DFormerV2Segmenter(_constant_runner(40, np.log(39.0 * 3)), "NYUDepthv2", (48, 64))
    rgb, depth = np.zeros((60, 80, 3), np.uint8), np.full((60, 80), 2.0, np.float32)
    result = seg.segment(rgb, depth)
    # floor has 39·3 times the weight of each of the other 39 classes: P(floor ∪ mat) = (117 + 1) / (117 + 39)
    assert result.confidence.shape == (60, 80)
    np.testing.assert_allclose(result.confidence, 118 / 156, atol=1e-5)
    assert result.traversable.all() and (result.classes == 1).all()


def test_bad_input_is_refused():
    seg = DFormerV2Segmenter(_constant_runner(40, 0.0), "NYUDepthv2", (48, 64))
    with pytest.raises(ValueError, match="depth must be an H×W float array"):
        seg.segment(np.zeros((60, 80, 3), np.uint8), np.zeros((30, 80), np.float32))
    with pytest.raises(ValueError, match="must lie in 0…36"):
        DFormerV2Segmenter(_constant_runner(37, 0.0), "SUNRGBD", (48, 64), traversable_classes=(1, 39))
    wrong = DFormerV2Segmenter(_constant_runner(37, 0.0), "NYUDepthv2", (48, 64))
    with pytest.raises(ValueError, match="returned 37 classes; NYUDepthv2 has 40"):
        wrong.segment(np.zeros((48, 64, 3), np.uint8), np.ones((48, 64), np.float32))


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from egonav.perception.dformerv2 import DFormerV2

    torch.manual_seed(0)
    model = DFormerV2("S", "NYUDepthv2").eval()
    path = tmp_path_factory.mktemp("dformer") / "DFormerv2_Small_NYU.pth"
    torch.save({"model": model.state_dict(), "epoch": 0}, path)
    return path


def _frame(seed=0):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 255, (96, 128, 3), dtype=np.uint8)
    depth = np.linspace(0.5, 4.0, 96, dtype=np.float32)[:, None].repeat(128, 1)
    return rgb, depth


def test_torch_segmenter_matches_the_model_on_encoded_inputs(checkpoint):
    import torch

    from egonav.perception.dformerv2 import load_dformerv2

    seg = DFormerV2Segmenter.from_file(checkpoint, (96, 128), runtime="torch")
    rgb, depth = _frame()
    result = seg.segment(rgb, depth)
    model = load_dformerv2(checkpoint)
    with torch.no_grad():
        full = model(*(torch.from_numpy(a) for a in seg.encode(rgb, depth)))[0]
    assert (result.classes == full.argmax(0).numpy()).mean() > 0.999
    assert result.traversable.dtype == bool and np.array_equal(result.traversable, result.confidence >= 0.5)


def test_onnx_export_agrees_with_torch(checkpoint, tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.perception.dformerv2 import export_dformerv2_onnx, load_dformerv2

    path = export_dformerv2_onnx(load_dformerv2(checkpoint), tmp_path / "dformer.onnx", 96, 128)
    onnx_seg = DFormerV2Segmenter.from_file(path)
    torch_seg = DFormerV2Segmenter.from_file(checkpoint, (96, 128))
    assert onnx_seg.input_size_hw == (96, 128) and onnx_seg.dataset == "NYUDepthv2"
    rgb, depth = _frame(1)
    encoded = torch_seg.encode(rgb, depth)
    np.testing.assert_allclose(onnx_seg.run(*encoded), torch_seg.run(*encoded), atol=1e-3)
    assert (onnx_seg.segment(rgb, depth).classes == torch_seg.segment(rgb, depth).classes).mean() > 0.99
    with pytest.raises(ValueError, match="at least 32×32"):
        export_dformerv2_onnx(load_dformerv2(checkpoint), tmp_path / "tiny.onnx", 16, 128)


def test_cli_segments_with_a_checkpoint_and_exports_it(checkpoint, tmp_path):
    pytest.importorskip("onnxruntime")
    from click.testing import CliRunner
    from PIL import Image

    from egonav.cli import main

    rgb, depth = _frame(2)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    np.save(tmp_path / "depth.npy", depth)
    runner = CliRunner()
    args = ["segment", "--backend", "dformerv2", "--rgb", str(tmp_path / "rgb.png"), "--depth", str(tmp_path / "depth.npy")]
    result = runner.invoke(main, [*args, "--checkpoint", str(checkpoint), "--input-size", "96x128", "--out",
                                  str(tmp_path / "torch")])
    assert result.exit_code == 0, result.output
    classes = np.load(tmp_path / "torch" / "classes.npy")
    assert classes.shape == (96, 128) and classes.max() < 40 and (tmp_path / "torch" / "confidence.png").is_file()
    exported = runner.invoke(main, ["export", "dformerv2", "--checkpoint", str(checkpoint), "--input-size", "96x128",
                                    "--out", str(tmp_path / "s.onnx")])
    assert exported.exit_code == 0 and "argmax agreement" in exported.output, exported.output
    result = runner.invoke(main, [*args, "--checkpoint", str(tmp_path / "s.onnx"), "--out", str(tmp_path / "onnx")])
    assert result.exit_code == 0, result.output
    assert (np.load(tmp_path / "onnx" / "classes.npy") == classes).mean() > 0.99
    missing = runner.invoke(main, [*args, "--out", str(tmp_path / "x")])
    assert missing.exit_code != 0 and "needs a checkpoint" in missing.output


def test_the_agent_configuration_selects_dformerv2(checkpoint):
    from egonav.config import load_config, missing_stages
    from egonav.geometry import CameraMount, PinholeCamera
    from egonav.perception import PerceptionConfig, make_segmenter

    config = load_config({"preset": "egonav", "perception": {"segmenter": "dformerv2", "checkpoint": str(checkpoint),
                                                             "learned_input_height": 96, "learned_input_width": 128}})
    assert missing_stages(config) == []
    seg = make_segmenter(config.perception, PinholeCamera.from_fov(128, 96, 90.0), CameraMount())
    assert isinstance(seg, DFormerV2Segmenter) and seg.input_size_hw == (96, 128)
    assert seg.traversable_classes.tolist() == [1, 19]
    with pytest.raises(ValueError, match="perception.checkpoint.*needs a checkpoint"):
        make_segmenter(PerceptionConfig(segmenter="dformerv2"), PinholeCamera.from_fov(128, 96, 90.0), CameraMount())


def test_a_checkpoint_on_onnxruntime_segments_as_on_torch(checkpoint):
    pytest.importorskip("onnxruntime")
    rgb, depth = _frame(4)
    on_torch = DFormerV2Segmenter.from_file(checkpoint, (96, 128), runtime="torch")
    on_ort = DFormerV2Segmenter.from_file(checkpoint, (96, 128), runtime="onnxruntime")
    a, b = on_torch.segment(rgb, depth), on_ort.segment(rgb, depth)
    assert np.abs(a.confidence - b.confidence).max() < 1e-3
    assert (a.classes == b.classes).mean() > 0.99
