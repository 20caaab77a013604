"""Training ViNT and NoMaD (egonav.prediction.training_vint), the -sim weight files, NoMaD on onnxruntime and
NoMaD's exploration mode."""

import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from click.testing import CliRunner  # noqa: E402

from egonav.cli import main  # noqa: E402
from egonav.prediction.training import TrajectoryDataset  # noqa: E402
from egonav.prediction.training_vint import (  # noqa: E402
    ExponentialMovingAverage,
    NetworkTrainConfig,
    frame_batches,
    nomad_loss,
    normalised_deltas,
    train_network,
)

SPACING = 0.0744
TINY = {"vint": {"obs_encoding_size": 32, "mha_num_attention_layers": 1},
        "nomad": {"encoding_size": 32, "attention_layers": 1, "down_dims": (16, 32)}}


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """Two straight drives of 32 frames at the training data's spacing, random 160×120 frames."""
    from PIL import Image

    root = tmp_path_factory.mktemp("drives")
    rng = np.random.default_rng(0)
    for t in range(2):
        folder = root / f"drive{t}"
        folder.mkdir()
        n = 32
        for i in range(n):
            Image.fromarray(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)).save(folder / f"{i}.jpg")
        with open(folder / "traj_data.pkl", "wb") as f:
            pickle.dump({"position": np.column_stack([np.arange(n) * SPACING, np.full(n, t)]), "yaw": np.zeros(n)}, f)
    (root / "dataset.yaml").write_text(f"name: tiny\nmetric_waypoint_spacing: {SPACING}\n")
    return root


def test_each_sample_of_an_epoch_appears_once_with_its_own_context(data_dir):
    data = TrajectoryDataset(data_dir, context_size=5, len_traj_pred=5, seed=1)
    seen = []
    for batch in frame_batches(data, batch=8, run=4):
        assert batch.context.shape[1] == 6 and batch.frames.shape[0] <= 2 * (4 + 5)
        for j, row in enumerate(batch.context.numpy()):
            np.testing.assert_array_equal(np.diff(row), 1)  # consecutive frames, oldest first
            # the stored current frame is the sample's own: find it among the drives
            current = batch.frames[row[-1]].numpy()
            matches = [(t, i) for t, (frames, _, _) in enumerate(data.trajectories) for i in range(len(frames))
                       if np.allclose(_normalised(frames[i]), current, atol=1e-5)]
            assert len(matches) == 1
            seen.append(matches[0])
            np.testing.assert_allclose(batch.actions[j].numpy(), data.labels(*matches[0]), atol=1e-6)
    expected = [(t, i) for t, (_, pos, _) in enumerate(data.trajectories) for i in range(5, len(pos) - 5)]
    assert sorted(seen) == expected


def _normalised(frame):
    from egonav.prediction.gnm import normalise_frames

    return normalise_frames([frame])[0]


def test_normalised_deltas_by_hand():
    # waypoints (1, 0), (2, 0.5) → deltas (1, 0), (1, 0.5); x: (1 + 2.5) / 7.5 · 2 − 1, y: (0 + 4) / 8 · 2 − 1 = 0
    out = normalised_deltas(torch.tensor([[[1.0, 0.0], [2.0, 0.5]]])).numpy()
    np.testing.assert_allclose(out, [[[3.5 / 7.5 * 2 - 1, 0.0], [3.5 / 7.5 * 2 - 1, 0.125]]], atol=1e-6)


def test_moving_average_copies_first_then_follows_the_schedule():
    model = torch.nn.Linear(1, 1, bias=False)
    model.weight.data.fill_(2.0)
    average = ExponentialMovingAverage(model)
    model.weight.data.fill_(4.0)
    average.update(model)  # decay 0: a copy
    assert average.model.weight.item() == pytest.approx(4.0)
    model.weight.data.fill_(0.0)
    average.update(model)  # decay 1 − 2^−0.75
    decay = 1 - 2 ** -0.75
    assert average.model.weight.item() == pytest.approx(4.0 * decay)


def test_nomad_loss_is_zero_when_nothing_is_trained(data_dir, monkeypatch):
    from egonav.prediction import training_vint
    from egonav.prediction.nomad import NoMaD

    data = TrajectoryDataset(data_dir, context_size=3, len_traj_pred=8, image_size=(96, 96), learn_angle=False)
    batch = next(frame_batches(data, batch=4, run=4))
    batch = type(batch)(batch.frames, batch.context, batch.goals, batch.distance, batch.actions,
                        torch.zeros_like(batch.mask))
    # every goal masked (the distance loss counts the used goals only) and no action trained (mask 0)
    monkeypatch.setattr(training_vint, "GOAL_MASK_PROBABILITY", 1.0)
    with torch.no_grad():
        loss = nomad_loss(NoMaD(**TINY["nomad"]).train(), batch, torch.Generator().manual_seed(0))
    assert loss.item() == 0.0


@pytest.mark.slow  # trains or evaluates several times; `make test-slow`
def test_nomad_trains_and_resumes_to_the_same_weights(data_dir, tmp_path, monkeypatch):
    config = NetworkTrainConfig(model="nomad", epochs=2, batch=8, run=4, architecture=TINY["nomad"], warmup_steps=2)
    straight = train_network(data_dir, tmp_path / "straight.pt", config, log=lambda _: None)
    resumed = tmp_path / "resumed.pt"
    train_network(data_dir, resumed, NetworkTrainConfig(**{**config.__dict__, "epochs": 1}), log=lambda _: None)
    messages = []
    train_network(data_dir, resumed, config, log=messages.append)
    assert "resuming" in messages[0]
    a, b = torch.load(straight, weights_only=True), torch.load(resumed, weights_only=True)
    assert a["step"] == b["step"] and a["ema_updates"] == b["ema_updates"] > 0
    for key in a["model"]:
        torch.testing.assert_close(a["model"][key], b["model"][key])
        torch.testing.assert_close(a["trained"][key], b["trained"][key])
    from egonav.prediction.nomad import load_nomad

    assert load_nomad(straight).vision_encoder.context_size == 3  # the checkpoint loads as a NoMaD


@pytest.mark.slow  # trains or evaluates several times; `make test-slow`
def test_a_checkpoint_of_another_network_is_refused(data_dir, tmp_path):
    out = tmp_path / "vint.pt"
    train_network(data_dir, out, NetworkTrainConfig(model="vint", epochs=1, batch=8, run=4,
                                                     architecture=TINY["vint"]), log=lambda _: None)
    with pytest.raises(ValueError, match="not of nomad"):
        train_network(data_dir, out, NetworkTrainConfig(model="nomad", epochs=2, architecture=TINY["nomad"]))


@pytest.fixture(scope="module")
def trained(data_dir, tmp_path_factory):
    """One epoch of each network (tiny sizes), exported as -sim files."""
    from egonav.sim.dataset import read_dataset_info

    root = tmp_path_factory.mktemp("trained")
    files = {}
    for kind in ("vint", "nomad"):
        ckpt = root / f"{kind}.pt"
        train_network(data_dir, ckpt, NetworkTrainConfig(model=kind, epochs=1, batch=8, run=4,
                                                         architecture=TINY[kind]), log=lambda _: None)
        result = CliRunner().invoke(main, ["export", f"{kind}-sim", "--checkpoint", str(ckpt), "--data",
                                           str(data_dir), "--out", str(root / f"{kind}.safetensors")])
        assert result.exit_code == 0, result.output
        files[kind] = (ckpt, root / f"{kind}.safetensors")
    assert read_dataset_info(data_dir)["name"] == "tiny"
    return files


@pytest.mark.parametrize("kind", ["vint", "nomad"])
def test_sim_files_drop_the_unused_parts_and_load_back_equal(trained, kind):
    from safetensors import safe_open

    from egonav.prediction.sim_networks import is_unused_key, load_any_network

    ckpt, weights = trained[kind]
    with safe_open(str(weights), "pt") as f:
        keys, meta = list(f.keys()), f.metadata()
    assert not any(is_unused_key(k) for k in keys) and meta["kind"] == kind and meta["epochs"] == "1"
    original, spacing = load_any_network(kind, ckpt)
    loaded, sim_spacing = load_any_network(kind, weights)
    assert spacing == sim_spacing == pytest.approx(SPACING)
    for key, value in original.state_dict().items():
        if not is_unused_key(key):
            torch.testing.assert_close(loaded.state_dict()[key], value.half().float() if value.is_floating_point() else value)


def test_a_sim_file_of_the_other_kind_is_named(trained):
    from egonav.checkpoints import CheckpointError
    from egonav.prediction.sim_networks import load_sim_network

    with pytest.raises(CheckpointError, match="not nomad-sim weights"):
        load_sim_network("nomad", trained["vint"][1])


def _query(image):
    from egonav.geometry import Pose2D
    from egonav.prediction.base import SubgoalQuery

    return SubgoalQuery(image, Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0))


def _waypoints(predictor, goal, frames):
    predictor.reset()
    for k, frame in enumerate(frames):
        predictor.push(frame, 0.25 * k)
    return predictor.predict(_query(goal)).waypoints


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(5)
    return [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8) for _ in range(5)]


def test_nomad_on_onnxruntime_samples_the_same_waypoints_as_torch(trained, frames, tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.prediction import PredictionConfig, make_predictor

    out = tmp_path / "nomad-onnx"
    result = CliRunner().invoke(main, ["export", "nomad", "--checkpoint", str(trained["nomad"][1]), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["dist_pred.onnx", "noise_pred.onnx", "vision_encoder.onnx"]
    goal = frames[0]
    common = {"context_size": 3, "metres_per_unit": SPACING}
    torch_run = make_predictor(PredictionConfig(predictor="nomad-sim", checkpoint=str(trained["nomad"][1]),
                                                runtime="torch", **common), None)
    onnx_run = make_predictor(PredictionConfig(predictor="nomad-onnx", checkpoint=str(out), **common), None)
    np.testing.assert_allclose(_waypoints(onnx_run, goal, frames), _waypoints(torch_run, goal, frames), atol=1e-4)


def test_exploration_ignores_the_goal_image(trained, frames):
    from egonav.prediction import PredictionConfig, make_predictor

    predictor = make_predictor(PredictionConfig(predictor="nomad-sim", checkpoint=str(trained["nomad"][1]),
                                                runtime="torch", context_size=3, goal_masked=True), None)
    first, second = _waypoints(predictor, frames[0], frames), _waypoints(predictor, frames[3][::-1], frames)
    np.testing.assert_array_equal(first, second)
    navigating = make_predictor(PredictionConfig(predictor="nomad-sim", checkpoint=str(trained["nomad"][1]),
                                                 runtime="torch", context_size=3), None)
    assert not np.array_equal(_waypoints(navigating, frames[0], frames), _waypoints(navigating, frames[3][::-1], frames))


def test_exploration_needs_a_nomad_predictor():
    from egonav.prediction import PredictionConfig, make_predictor

    with pytest.raises(ValueError, match="goal_masked"):
        make_predictor(PredictionConfig(predictor="gnm-sim", goal_masked=True), None)


def test_vint_sim_file_runs_as_a_predictor_on_both_runtimes(trained, frames):
    pytest.importorskip("onnxruntime")
    from egonav.prediction import PredictionConfig, make_predictor

    ways = [_waypoints(make_predictor(PredictionConfig(predictor="vint-sim", checkpoint=str(trained["vint"][1]),
                                                       runtime=runtime), None), frames[0], frames)
            for runtime in ("torch", "onnxruntime")]
    np.testing.assert_allclose(ways[0], ways[1], atol=1e-4)


@pytest.mark.slow  # trains or evaluates several times; `make test-slow`
def test_evaluation_prints_a_row_per_network(trained, data_dir):
    result = CliRunner().invoke(main, ["evaluate", "predictors", "--data", str(data_dir), "--checkpoint", "gnm-sim",
                                       "--vint", str(trained["vint"][1]), "--nomad", str(trained["nomad"][1])])
    assert result.exit_code == 0, result.output
    for name in ("gnm-sim", "vint.safetensors", "nomad.safetensors", "straight ahead"):
        assert f"| {name} |" in result.output


def _saved_tiny(kind: str, runtime: str, tmp_path):
    """(a seeded tiny network of ``kind``, its state_dict file) for a test on ``runtime``."""
    if runtime == "onnxruntime":
        pytest.importorskip("onnxruntime")
    from egonav.prediction.sim_networks import build_network

    torch.manual_seed(0)
    model = build_network(kind, TINY[kind]).eval()
    torch.save(model.state_dict(), tmp_path / "w.pt")
    return model, tmp_path / "w.pt"


@pytest.mark.parametrize("runtime", ["torch", "onnxruntime"])
def test_the_split_vint_gives_the_whole_networks_outputs(runtime, tmp_path):
    from egonav.prediction.factored import factored_vint_runner

    model, weights = _saved_tiny("vint", runtime, tmp_path)
    runner = factored_vint_runner(model, runtime, weights)
    rng = np.random.default_rng(0)
    frames = rng.standard_normal((7, 3, 64, 85)).astype(np.float32)
    goals = rng.standard_normal((3, 3, 64, 85)).astype(np.float32)
    for start in (0, 1):  # the second context shares 5 frames with the first: only one is encoded anew
        obs = frames[start:start + 6].reshape(1, 18, 64, 85)
        with torch.no_grad():
            dist, actions = model(torch.from_numpy(np.repeat(obs, 3, axis=0)), torch.from_numpy(goals))
        np.testing.assert_allclose(runner.distances(obs, goals), dist.numpy().ravel(), atol=1e-4)
        np.testing.assert_allclose(runner(obs, goals[:1])[1], actions.numpy()[:1], atol=1e-4)


@pytest.mark.parametrize("runtime", ["torch", "onnxruntime"])
def test_the_split_nomad_encoder_gives_the_whole_encoders_conditioning(runtime, tmp_path):
    from egonav.prediction.factored import factored_nomad_parts
    from egonav.prediction.nomad import torch_parts

    model, weights = _saved_tiny("nomad", runtime, tmp_path)
    split, whole = factored_nomad_parts(model, runtime, weights), torch_parts(model)
    rng = np.random.default_rng(1)
    obs = rng.standard_normal((1, 12, 96, 96)).astype(np.float32)
    goals = rng.standard_normal((2, 3, 96, 96)).astype(np.float32)
    mask = np.array([0, 1])
    np.testing.assert_allclose(split.encode(obs, goals, mask), whole.encode(obs, goals, mask), atol=1e-4)


def test_naming_a_predictor_sets_its_released_context():
    from egonav.prediction import predictor_overrides

    assert predictor_overrides("nomad-sim")["prediction.context_size"] == 3
    assert predictor_overrides("gnm-sim")["prediction.context_size"] == 5  # also on top of the nomad preset
    assert "prediction.context_size" not in predictor_overrides("map-poses")
