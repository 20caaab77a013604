"""GNM against the official model's golden outputs (../shared/conformance)."""

import sys
import types

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.checkpoints import CheckpointError  # noqa: E402
from egonav.geometry import Pose2D  # noqa: E402
from egonav.prediction.base import SubgoalQuery  # noqa: E402
from egonav.prediction.gnm import GNM, GnmPredictor, load_gnm, preprocess_frames, torch_runner  # noqa: E402
from tests.conformance import checksum, fixture, manifest, recipe_weights  # noqa: E402


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("gnm_golden.npz"))


def _model(golden, variant="gnm"):
    entries = manifest("gnm_state_dict_manifest.json", variant)
    model = GNM(5, 5, variant == "gnm", 1024, 1024)
    ours = [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert ours == entries
    weights = recipe_weights(entries, "R2")
    expected = golden["weights_sha256" if variant == "gnm" else "noangle_weights_sha256"]
    assert checksum(entries, weights) == str(expected)
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.fixture(scope="module")
def model(golden):
    return _model(golden)


def _close(ours, ref, atol=1e-4, rtol=1e-4):
    np.testing.assert_allclose(np.asarray(ours, dtype=np.float64), np.asarray(ref, dtype=np.float64), atol=atol, rtol=rtol)


def test_outputs_and_intermediates_match(model, golden):
    obs, goal = torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"])
    with torch.no_grad():
        obs_map = model.obs_mobilenet(obs)
        goal_map = model.goal_mobilenet(torch.cat([obs, goal], 1))
        _close(obs_map, golden["obs_map"], atol=1e-3)
        _close(goal_map, golden["goal_map"], atol=1e-3)
        _close(model.encode(obs, goal), golden["z"], atol=2e-4)
        dist, action = model(obs, goal)
    _close(dist, golden["dist"])
    _close(action, golden["action"])


def test_batch_and_other_size(model, golden):
    with torch.no_grad():
        obs = torch.from_numpy(golden["obs"]).repeat(4, 1, 1, 1)
        dist, action = model(obs, torch.from_numpy(golden["batch_goal"]))
        _close(dist, golden["batch_dist"])
        _close(action, golden["batch_action"])
        dist, action = model(torch.from_numpy(golden["obs_96x96"]), torch.from_numpy(golden["goal_96x96"]))
        _close(dist, golden["dist_96x96"])
        _close(action, golden["action_96x96"])


def test_no_angle_variant(golden):
    model = _model(golden, "gnm_learn_angle_false")
    with torch.no_grad():
        dist, action = model(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]))
    _close(dist, golden["noangle_dist"])
    _close(action, golden["noangle_action"])


def _official_layout_checkpoint(model, path, data_parallel=False):
    """Save like the official training loop: the whole module pickled under 'model', its classes under the
    official module paths (vint_train.models.gnm.gnm.GNM, torchvision's InvertedResidual), plus an optimizer."""
    fake = {}
    for name in ("vint_train", "vint_train.models", "vint_train.models.gnm", "vint_train.models.gnm.gnm",
                 "torchvision", "torchvision.models", "torchvision.models.mobilenetv2"):
        fake[name] = sys.modules.setdefault(name, types.ModuleType(name))
    classes = {}
    for cls, module, name in ((GNM, "vint_train.models.gnm.gnm", "GNM"),
                              (type(model.obs_mobilenet[1]), "torchvision.models.mobilenetv2", "InvertedResidual")):
        official = type(name, (cls,), {"__module__": module})
        setattr(fake[module], name, official)
        classes[cls] = official
    try:
        for m in model.modules():
            if type(m) in classes:
                m.__class__ = classes[type(m)]
        wrapped = torch.nn.DataParallel(model) if data_parallel else model
        torch.save({"epoch": 3, "model": wrapped, "optimizer": torch.optim.Adam(model.parameters(), lr=7e-4),
                    "avg_total_test_loss": 1.0, "scheduler": None}, path)
    finally:
        for m in model.modules():
            for ours, official in classes.items():
                if type(m) is official:
                    m.__class__ = ours
        for name in fake:
            if isinstance(sys.modules.get(name), types.ModuleType) and name.startswith(("vint_train", "torchvision")):
                del sys.modules[name]


@pytest.mark.parametrize("data_parallel", [False, True])
def test_official_pickled_checkpoint_loads_without_the_official_classes(model, golden, tmp_path, data_parallel):
    path = tmp_path / "gnm.pth"
    _official_layout_checkpoint(model, path, data_parallel)
    assert "vint_train" not in sys.modules
    loaded = load_gnm(path)
    assert "vint_train" not in sys.modules  # nothing of the official package was imported or created
    with torch.no_grad():
        dist, action = loaded(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]))
    _close(dist, golden["dist"])
    _close(action, golden["action"])


def test_plain_state_dict_loads_and_bad_files_are_named(model, tmp_path):
    torch.save(model.state_dict(), tmp_path / "sd.pt")
    assert isinstance(load_gnm(tmp_path / "sd.pt"), GNM)
    state = model.state_dict()
    state.pop("dist_predictor.0.bias")
    torch.save(state, tmp_path / "missing.pt")
    with pytest.raises(CheckpointError, match="missing keys .*dist_predictor.0.bias"):
        load_gnm(tmp_path / "missing.pt")
    other = GNM(5, 8, True, 512, 512).state_dict()
    torch.save(other, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="keys of another shape|missing keys"):
        _load_into_released(tmp_path / "other.pt")
    (tmp_path / "trunc.pt").write_bytes((tmp_path / "sd.pt").read_bytes()[:5000])
    with pytest.raises(CheckpointError, match="trunc.pt"):
        load_gnm(tmp_path / "trunc.pt")
    torch.save({"w": torch.zeros(1)}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a GNM checkpoint"):
        load_gnm(tmp_path / "foreign.pt")


def _load_into_released(path):
    from egonav.checkpoints import load_state_dict_file, strict_load

    strict_load(GNM(), load_state_dict_file(path), "GNM(5, 5, True, 1024, 1024)")


def test_preprocessing_crops_to_4_3_resizes_and_normalises():
    wide = np.zeros((120, 213, 3), np.uint8)
    wide[:, :26] = 255  # the left 26 columns fall outside the 160-wide 4:3 centre crop
    x = preprocess_frames([wide, wide])
    assert x.shape == (1, 6, 64, 85) and x.dtype == np.float32
    black = (0 - np.array([0.485, 0.456, 0.406])) / np.array([0.229, 0.224, 0.225])
    np.testing.assert_allclose(x[0, :3, 32, 0], black, rtol=1e-5)


def test_context_is_sampled_at_the_training_spacing(model):
    predictor = GnmPredictor(torch_runner(model))
    frames = [np.full((48, 64, 3), i, np.uint8) for i in range(20)]
    for i, f in enumerate(frames):
        predictor.push(f, i * 0.125)  # 8 Hz camera
    picked = [int(f[0, 0, 0]) for f in predictor.context()]
    # now = 2.375 s: the frames at 1.125, 1.375, 1.625, 1.875, 2.125 s, then the current one
    assert picked == [9, 11, 13, 15, 17, 19]


def test_context_not_yet_full_repeats_the_oldest_frame(model):
    predictor = GnmPredictor(torch_runner(model))
    predictor.push(np.full((48, 64, 3), 1, np.uint8), 0.0)
    predictor.push(np.full((48, 64, 3), 2, np.uint8), 0.25)
    assert [int(f[0, 0, 0]) for f in predictor.context()] == [1, 1, 1, 1, 1, 2]
    query = SubgoalQuery(np.zeros((48, 64, 3), np.uint8), Pose2D.identity(), Pose2D.identity())
    prediction = predictor.predict(query)
    assert prediction.waypoints.shape == (5, 3) and prediction.distance is not None
    np.testing.assert_allclose(prediction.waypoint, prediction.waypoints[2])


def test_onnx_export_matches_torch(model, golden, tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.prediction.onnx_gnm import export_gnm_onnx, onnx_runner

    path = export_gnm_onnx(model, tmp_path / "gnm.onnx")
    dist, action = onnx_runner(path)(golden["obs"], golden["goal"])
    _close(dist, golden["dist"])
    _close(action, golden["action"])
    batch = onnx_runner(path)(np.repeat(golden["obs"], 4, axis=0), golden["batch_goal"])
    _close(batch[1], golden["batch_action"])


def test_cli_export_gnm(model, tmp_path):
    pytest.importorskip("onnxruntime")
    from click.testing import CliRunner

    from egonav.cli import main

    torch.save(model.state_dict(), tmp_path / "gnm.pt")
    result = CliRunner().invoke(main, ["export", "gnm", "--checkpoint", str(tmp_path / "gnm.pt"),
                                       "--out", str(tmp_path / "gnm.onnx")])
    assert result.exit_code == 0, result.output
    gap = float(result.output.rsplit(" ", 1)[-1])
    assert gap < 1e-3 and (tmp_path / "gnm.onnx").stat().st_size > 30e6


def test_frames_preprocessed_once_give_the_network_the_official_input():
    seen = []

    def run(obs, goal):
        seen.append((obs, goal))
        return np.zeros((1, 1), np.float32), np.zeros((1, 5, 4), np.float32)

    rng = np.random.default_rng(5)
    predictor = GnmPredictor(run)
    for i in range(9):
        predictor.push(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), 0.25 * i)
    goals = [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8) for _ in range(2)]
    for goal in (goals[0], goals[1], goals[0]):
        predictor.predict(SubgoalQuery(goal, Pose2D.identity(), Pose2D.identity()))
    np.testing.assert_array_equal(seen[0][0], preprocess_frames(predictor.context()))
    for (_, goal_input), goal in zip(seen, (goals[0], goals[1], goals[0])):
        np.testing.assert_array_equal(goal_input, preprocess_frames([goal]))
