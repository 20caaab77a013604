import numpy as np
import pytest

torch = pytest.importorskip("torch")

from click.testing import CliRunner  # noqa: E402

from egonav.cli import main  # noqa: E402
from egonav.prediction import PredictionConfig  # noqa: E402
from egonav.prediction.gnm import GNM, load_gnm  # noqa: E402
from egonav.prediction.training import (  # noqa: E402
    MAX_DIST,
    TrainConfig,
    TrajectoryDataset,
    expected_distance_label,
    gnm_loss,
    init_output_biases,
    learning_rate,
    seed_epoch_sampling,
)

FRAMES_PER_DRIVE = 40  # an epoch of a few seconds; the training loader reads as many frames as the poses name


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    """Two exported simulator drives, each cut to its first FRAMES_PER_DRIVE frames."""
    import pickle

    root = tmp_path_factory.mktemp("data")
    assert CliRunner().invoke(main, ["dataset", "export", "--scenes", "2", "--per-scene", "1", "--out",
                                     str(root)]).exit_code == 0
    for poses_file in root.glob("*/traj_data.pkl"):
        with open(poses_file, "rb") as f:
            poses = pickle.load(f)
        with open(poses_file, "wb") as f:
            pickle.dump({key: value[:FRAMES_PER_DRIVE] for key, value in poses.items()}, f)
    return root


def test_samples_follow_the_official_recipe(dataset_dir):
    data = TrajectoryDataset(dataset_dir, seed=0)
    obs, goal, dist, action, mask = data[0]
    assert obs.shape == (18, 64, 85) and goal.shape == (3, 64, 85) and action.shape == (5, 4)
    assert 1 <= float(dist) <= MAX_DIST
    assert float(mask) == float(2 < float(dist) < 10)  # the first draw of this seed is not a negative
    a = action.numpy()
    np.testing.assert_allclose(np.hypot(a[:, 2], a[:, 3]), 1.0, atol=1e-6)  # (cos, sin)
    assert (np.diff(a[:, 0]) > -0.5).all()  # positions move forward along the drive


def test_augmentation_mirrors_images_and_labels_together(dataset_dir):
    data = TrajectoryDataset(dataset_dir, seed=3, augment=True)
    t, i = data.index[40]
    plain = data.labels(t, i)
    mirrored = plain * np.array([1.0, -1.0, 1.0, -1.0], dtype=np.float32)
    seen = set()
    for _ in range(20):
        _, _, _, action, _ = data[40]
        if np.allclose(action.numpy(), plain):
            seen.add("plain")
        else:
            np.testing.assert_allclose(action.numpy(), mirrored)
            seen.add("mirrored")
    assert seen == {"plain", "mirrored"}


def test_unaugmented_samples_are_the_deployment_preprocessing(dataset_dir):
    from PIL import Image

    from egonav.prediction.gnm import preprocess_frames

    data = TrajectoryDataset(dataset_dir, seed=0)
    t, i = data.index[0]
    folder = sorted(p for p in dataset_dir.iterdir() if p.is_dir())[t]
    frames = [np.asarray(Image.open(folder / f"{j}.jpg").convert("RGB")) for j in range(i - 5, i + 1)]
    obs, *_ = data[0]
    np.testing.assert_allclose(obs.numpy(), preprocess_frames(frames)[0], atol=1e-6)


def test_loss_hand_value():
    dist_pred, dist = torch.tensor([[3.0]]), torch.tensor([[1.0]])
    action_pred, action = torch.ones(1, 5, 4), torch.zeros(1, 5, 4)
    loss = gnm_loss(dist_pred, action_pred, dist, action, torch.tensor([1.0]))
    assert float(loss) == pytest.approx(0.5 * 1e-2 * 4.0 + 0.5 * 1.0 / 1.01, rel=1e-6)


def test_expected_distance_label_hand_value():
    # 20/21 of the goals uniform in 1..20 (mean 10.5), 1/21 negatives labelled 20
    assert expected_distance_label() == pytest.approx((20 * 10.5 + 20) / 21)


def test_output_biases_start_at_straight_ahead_and_the_mean_distance():
    model = GNM(5, 5, True, 1024, 1024)
    init_output_biases(model)
    torch.nn.init.zeros_(model.dist_predictor[0].weight)
    torch.nn.init.zeros_(model.action_predictor[0].weight)  # the heads now output their biases alone
    model.eval()
    with torch.no_grad():
        dist, action = model(torch.zeros(2, 18, 64, 85), torch.zeros(2, 3, 64, 85))
    np.testing.assert_allclose(dist.numpy(), expected_distance_label(), rtol=1e-6)
    expected = np.array([[k, 0.0, 1.0, 0.0] for k in range(1, 6)])  # x = 1…5 spacings, y = 0, yaw 0
    np.testing.assert_allclose(action.numpy(), np.broadcast_to(expected, (2, 5, 4)), atol=1e-6)


def test_learning_rate_warms_up_linearly_then_stays():
    config = TrainConfig(lr=1e-3, warmup_steps=4)
    assert [learning_rate(k, config) for k in range(6)] == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    assert learning_rate(0, TrainConfig(lr=1e-3, warmup_steps=0)) == 1e-3


def _distance_bias_after_one_frozen_epoch(dataset_dir, out, *flags) -> float:
    result = CliRunner().invoke(main, ["train", "gnm", "--data", str(dataset_dir), "--out", str(out), "--epochs", "1",
                                       "--batch", "32", "--lr", "1e-12", *flags])  # lr 1e-12: weights stay put
    assert result.exit_code == 0, result.output
    return float(torch.load(out, weights_only=True)["model"]["dist_predictor.0.bias"])


def test_training_starts_the_distance_head_at_the_mean_label(dataset_dir, tmp_path):
    bias = _distance_bias_after_one_frozen_epoch(dataset_dir, tmp_path / "gnm.pt")
    assert bias == pytest.approx(expected_distance_label(), abs=1e-6)


def test_official_start_keeps_the_default_head_initialisation(dataset_dir, tmp_path):
    bias = _distance_bias_after_one_frozen_epoch(dataset_dir, tmp_path / "gnm.pt", "--official-start")
    assert abs(bias) < 1.0 / np.sqrt(32)  # torch's default bias init: uniform within ±1/sqrt(fan_in)


def test_a_fine_tune_starts_from_the_given_weights(dataset_dir, tmp_path):
    from egonav.prediction.gnm_sim import load_gnm_sim

    shipped, _ = load_gnm_sim()
    bias = _distance_bias_after_one_frozen_epoch(dataset_dir, tmp_path / "gnm.pt", "--init", "gnm-sim")
    assert bias == pytest.approx(float(shipped.dist_predictor[0].bias.detach()), abs=1e-6)
    assert torch.load(tmp_path / "gnm.pt", weights_only=True)["init"].startswith("gnm-sim (")


def test_a_fine_tune_refuses_an_official_start(dataset_dir, tmp_path):
    result = CliRunner().invoke(main, ["train", "gnm", "--data", str(dataset_dir), "--out", str(tmp_path / "g.pt"),
                                       "--init", "gnm-sim", "--official-start"])
    assert result.exit_code != 0 and "--init" in result.output


def test_train_resumes_and_the_checkpoint_loads(dataset_dir, tmp_path):
    out = tmp_path / "gnm.pt"
    runner = CliRunner()
    first = runner.invoke(main, ["train", "gnm", "--data", str(dataset_dir), "--out", str(out), "--epochs", "1",
                                 "--batch", "32"])
    assert first.exit_code == 0, first.output
    second = runner.invoke(main, ["train", "gnm", "--data", str(dataset_dir), "--out", str(out), "--epochs", "2",
                                  "--batch", "32"])
    assert second.exit_code == 0 and "resuming" in second.output and "epoch 1:" in second.output
    model = load_gnm(out)  # the predictor loads our training checkpoints strictly too
    assert model.context_size == 5


def test_epoch_sampling_depends_on_the_seed_and_epoch_alone(dataset_dir):
    data, shuffle = TrajectoryDataset(dataset_dir), torch.Generator()

    def draws(epoch: int) -> tuple[list[int], list[float]]:  # what the loader of this epoch would draw first
        seed_epoch_sampling(data, shuffle, 0, epoch)
        order = list(torch.utils.data.RandomSampler(data, generator=shuffle))[:8]
        return order, [float(data[k][2]) for k in order]

    resumed = draws(1)  # epoch 1 as a resumed run starts it
    draws(0)
    assert draws(1) == resumed  # epoch 1 after epoch 0, as in an uninterrupted run
    assert draws(2) != resumed


def test_gnm_sim_export_round_trips_in_float16(dataset_dir, tmp_path):
    from egonav.prediction.gnm import preprocess_frames
    from egonav.prediction.gnm_runtime import gnm_sim_predictor
    from egonav.prediction.gnm_sim import load_gnm_sim

    ckpt, weights = tmp_path / "gnm.pt", tmp_path / "gnm_sim.safetensors"
    runner = CliRunner()
    assert runner.invoke(main, ["train", "gnm", "--data", str(dataset_dir), "--out", str(ckpt), "--epochs", "1",
                                "--batch", "32"]).exit_code == 0
    result = runner.invoke(main, ["export", "gnm-sim", "--checkpoint", str(ckpt), "--data", str(dataset_dir),
                                  "--out", str(weights)])
    assert result.exit_code == 0, result.output
    assert weights.stat().st_size < 25e6
    model, meta = load_gnm_sim(weights)
    spacing = torch.load(ckpt, weights_only=True)["metric_waypoint_spacing"]
    assert float(meta["metric_waypoint_spacing"]) == pytest.approx(spacing) and meta["epochs"] == "1"
    reference = load_gnm(ckpt)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(7)]
    obs, goal = torch.from_numpy(preprocess_frames(frames[:6])), torch.from_numpy(preprocess_frames(frames[6:]))
    with torch.no_grad():
        for a, b in zip(model(obs, goal), reference(obs, goal)):
            np.testing.assert_allclose(a.numpy(), b.numpy(), atol=0.05, rtol=0.02)  # float16 weights
    predictor = gnm_sim_predictor(PredictionConfig(predictor="gnm-sim", checkpoint=str(weights)))
    assert predictor.config.metres_per_unit == pytest.approx(spacing)
    with pytest.raises(ValueError, match="not a checkpoint written by `egonav train gnm`"):
        from egonav.prediction.gnm_sim import write_gnm_sim

        torch.save(model.state_dict(), tmp_path / "plain.pt")
        write_gnm_sim(tmp_path / "plain.pt", tmp_path / "x.safetensors", {})


def test_batch_norm_recalibration_is_the_average_over_the_batches():
    from egonav.prediction.training import recalibrate_batch_norm

    class Tiny(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.bn = torch.nn.BatchNorm2d(2)

        def forward(self, obs, goal):
            return self.bn(obs)

    gen = torch.Generator().manual_seed(0)
    batches = [(torch.randn(8, 2, 3, 3, generator=gen) + k, torch.zeros(1)) for k in range(3)]
    model = Tiny()
    model.bn.running_mean.fill_(100.0)
    recalibrate_batch_norm(model, batches[:2], lambda batch: model(*batch))  # the batches given count
    expected = torch.stack([b[0].mean(dim=(0, 2, 3)) for b in batches[:2]]).mean(0)
    torch.testing.assert_close(model.bn.running_mean, expected)
    assert model.bn.momentum == 0.1 and not model.training


def test_onnx_export_of_gnm_sim_keeps_its_metres_per_unit(tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.geometry import Pose2D
    from egonav.prediction import PredictionConfig
    from egonav.prediction.base import SubgoalQuery
    from egonav.prediction.gnm_runtime import gnm_sim_predictor
    from egonav.prediction.gnm_sim import load_gnm_sim
    from egonav.prediction.onnx_gnm import onnx_predictor

    out = tmp_path / "gnm_sim.onnx"
    result = CliRunner().invoke(main, ["export", "gnm", "--checkpoint", "gnm-sim", "--out", str(out)])
    assert result.exit_code == 0, result.output
    exported = onnx_predictor(PredictionConfig(checkpoint=str(out), metres_per_unit=0.05))
    assert exported.config.metres_per_unit == pytest.approx(float(load_gnm_sim()[1]["metric_waypoint_spacing"]))
    shipped = gnm_sim_predictor()
    rng = np.random.default_rng(1)
    for t in range(6):
        frame = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
        exported.push(frame, 0.25 * t)
        shipped.push(frame, 0.25 * t)
    query = SubgoalQuery(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), Pose2D(0, 0, 0), Pose2D(1, 0, 0))
    np.testing.assert_allclose(exported.predict(query).waypoints, shipped.predict(query).waypoints, atol=1e-4)


def test_export_gnm_names_a_missing_checkpoint(tmp_path):
    result = CliRunner().invoke(main, ["export", "gnm", "--checkpoint", str(tmp_path / "none.pth"),
                                       "--out", str(tmp_path / "x.onnx")])
    assert result.exit_code == 2 and "none.pth: checkpoint file does not exist" in result.output


def test_cli_evaluates_the_shipped_model_beside_the_baselines(dataset_dir):
    result = CliRunner().invoke(main, ["evaluate", "predictors", "--data", str(dataset_dir)])
    assert result.exit_code == 0, result.output
    rows = [line for line in result.output.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [r.split("|")[1].strip() for r in rows] == ["gnm-sim", "straight ahead",
                                                        "map poses (true poses, range given)", "ground truth"]
    assert rows[-1].split("|")[2].strip().startswith("0.000 / 0.000")  # the truth has no error
