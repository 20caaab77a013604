"""ViNT against the official model's golden outputs (../shared/conformance, section 6)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.prediction.gnm import normalise_frames  # noqa: E402
from egonav.prediction.vint import ViNT  # noqa: E402
from tests.conformance import checksum, fixture, manifest, recipe_weights  # noqa: E402


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("vint_golden.npz"))


def build(golden, variant):
    """Our ViNT with the recipe weights of ``variant`` (state_dict layout and checksum checked first)."""
    late = variant == "vint_late_fusion"
    entries = manifest("vint_state_dict_manifest.json", variant)
    model = ViNT(context_size=0 if late else 5, late_fusion=late)
    ours = [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert ours == entries
    stored = golden["lf_pos_enc" if late else "pos_enc"]
    # our constructor's float32 sin/cos agree with the official build's to a few ulp (≤ 1.8e-7 here: torch versions
    # differ there); the checkpoint's buffer is what a model runs with, so the stored one is loaded
    np.testing.assert_allclose(model.decoder.positional_encoding.pos_enc.numpy(), stored, rtol=0, atol=5e-7)
    weights = recipe_weights(entries, "R2", {"decoder.positional_encoding.pos_enc": stored})
    assert checksum(entries, weights) == str(golden["lf_weights_sha256" if late else "weights_sha256"])
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.fixture(scope="module")
def model(golden):
    return build(golden, "vint")


def close(ours, ref, atol=1e-4, rtol=1e-4):
    np.testing.assert_allclose(np.asarray(ours, dtype=np.float64), np.asarray(ref, dtype=np.float64), atol=atol, rtol=rtol)


def test_frames_become_the_model_inputs_bit_exactly(golden):
    np.testing.assert_array_equal(normalise_frames(list(golden["obs_frames_uint8"])), golden["obs"])
    np.testing.assert_array_equal(normalise_frames([golden["goal_frame_uint8"]]), golden["goal"])


def test_features_tokens_and_transformer_match(model, golden):
    obs, goal = torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"])
    with torch.no_grad():
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)
        close(model.obs_encoder.pooled(frames)[None], golden["obs_feat"])
        close(model.goal_encoder.pooled(torch.cat([obs[:, 15:], goal], 1)), golden["goal_feat"])
        tokens = model.tokens(obs, goal)
        close(tokens, golden["tokens"])
        close(model.decoder.sa_decoder(model.decoder.positional_encoding(tokens)), golden["transformer_out"], atol=2e-4)
        close(model.decoder(tokens), golden["final_repr"], atol=2e-4)
        close(model.action_predictor(model.decoder(tokens)), golden["action_raw"])


def test_distance_and_actions_match(model, golden):
    with torch.no_grad():
        dist, action = model(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]))
    close(dist, golden["dist"])
    close(action, golden["action"])
    close(dist, golden["dist_fp64"], atol=1e-4)


def test_a_batch_keeps_each_contexts_frames_together(model, golden):
    with torch.no_grad():
        obs, goal = torch.from_numpy(golden["batch_obs"]), torch.from_numpy(golden["batch_goal"])
        close(model.tokens(obs, goal), golden["batch_tokens"])
        dist, action = model(obs, goal)
    close(dist, golden["batch_dist"])
    close(action, golden["batch_action"])


def test_late_fusion_matches(golden):
    late = build(golden, "vint_late_fusion")
    with torch.no_grad():
        dist, action = late(torch.from_numpy(golden["lf_obs"]), torch.from_numpy(golden["lf_goal"]))
    close(dist, golden["lf_dist"])
    close(action, golden["lf_action"])


def official_layout_checkpoint(model, path):
    """Save as the official training loop does: the whole module pickled under 'model', its classes under the
    official module paths (vint_train's ViNT and decoder, efficientnet_pytorch's EfficientNet and MBConvBlock)."""
    import sys
    import types

    from egonav.prediction.efficientnet import EfficientNetB0, MBConvBlock
    from egonav.prediction.vint import MultiLayerDecoder, PositionalEncoding

    official = {ViNT: ("vint_train.models.vint.vint", "ViNT"),
                MultiLayerDecoder: ("vint_train.models.vint.self_attention", "MultiLayerDecoder"),
                PositionalEncoding: ("vint_train.models.vint.self_attention", "PositionalEncoding"),
                EfficientNetB0: ("efficientnet_pytorch.model", "EfficientNet"),
                MBConvBlock: ("efficientnet_pytorch.model", "MBConvBlock")}
    created, classes = [], {}
    for ours, (module, name) in official.items():
        for part in [".".join(module.split(".")[: i + 1]) for i in range(module.count(".") + 1)]:
            if part not in sys.modules:
                sys.modules[part] = types.ModuleType(part)
                created.append(part)
        classes[ours] = type(name, (ours,), {"__module__": module})
        setattr(sys.modules[module], name, classes[ours])
    try:
        for m in model.modules():
            if type(m) in classes:
                m.__class__ = classes[type(m)]
        torch.save({"epoch": 7, "model": model, "optimizer": None}, path)
    finally:
        for m in model.modules():
            for ours, cls in classes.items():
                if type(m) is cls:
                    m.__class__ = ours
        for name in created:
            del sys.modules[name]


def test_an_official_pickled_checkpoint_loads_without_the_official_classes(model, golden, tmp_path):
    import sys

    from egonav.prediction.vint import load_vint

    official_layout_checkpoint(model, tmp_path / "vint.pth")
    assert "vint_train" not in sys.modules and "efficientnet_pytorch" not in sys.modules
    loaded = load_vint(tmp_path / "vint.pth")
    assert "vint_train" not in sys.modules and "efficientnet_pytorch" not in sys.modules
    with torch.no_grad():
        dist, action = loaded(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]))
    close(dist, golden["dist"])
    close(action, golden["action"])


def test_a_checkpoint_with_a_missing_or_misshaped_key_is_named(model, tmp_path):
    from egonav.checkpoints import CheckpointError
    from egonav.prediction.vint import load_vint

    state = dict(model.state_dict())
    state.pop("decoder.sa_layer.norm1.bias")
    torch.save(state, tmp_path / "missing.pt")
    with pytest.raises(CheckpointError, match="missing keys .*decoder.sa_layer.norm1.bias"):
        load_vint(tmp_path / "missing.pt")
    torch.save({"obs_encoder._conv_stem.weight": torch.zeros(32, 3, 3, 3)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not a ViNT checkpoint"):
        load_vint(tmp_path / "other.pt")


def test_the_vint_predictor_reads_the_third_waypoint_and_onnxruntime_agrees(model, tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.geometry import Pose2D
    from egonav.prediction import PredictionConfig, make_predictor
    from egonav.prediction.base import SubgoalQuery
    from egonav.sim.robot import RobotConfig

    torch.save(model.state_dict(), tmp_path / "vint.pt")
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8) for _ in range(8)]
    goal = SubgoalQuery(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), Pose2D.identity(), Pose2D.identity())
    results = {}
    for runtime in ("torch", "onnxruntime"):
        predictor = make_predictor(PredictionConfig(predictor="vint", checkpoint=str(tmp_path / "vint.pt"),
                                                    runtime=runtime), RobotConfig().camera())
        for i, frame in enumerate(frames):
            predictor.push(frame, 0.25 * i)
        results[runtime] = predictor.predict(goal)
    ours, onnx = results["torch"], results["onnxruntime"]
    np.testing.assert_array_equal(ours.waypoint, ours.waypoints[2])
    np.testing.assert_allclose(onnx.waypoints[:, :2], ours.waypoints[:, :2], atol=1e-4 * 0.05)  # 1e-4 units, in m
    assert abs(onnx.distance - ours.distance) < 1e-3


def test_egonav_export_vint_writes_a_checked_onnx_file(model, tmp_path):
    pytest.importorskip("onnxruntime")
    from click.testing import CliRunner

    from egonav.cli import main

    torch.save(model.state_dict(), tmp_path / "vint.pt")
    result = CliRunner().invoke(main, ["export", "vint", "--checkpoint", str(tmp_path / "vint.pt"), "--out",
                                       str(tmp_path / "vint.onnx")])
    assert result.exit_code == 0, result.output
    gap = float(result.output.rsplit("max |difference| ", 1)[1])
    assert gap < 1e-3 and (tmp_path / "vint.onnx").stat().st_size > 80e6  # the weights the forward pass uses, float32
