"""Predictor evaluation against the geometric ground truth: hand-checkable cases on synthetic drives."""

import pickle

import numpy as np
import pytest
import yaml

pytest.importorskip("torch")

from PIL import Image  # noqa: E402

from egonav.prediction.evaluation import (  # noqa: E402
    evaluate_predictors,
    evaluation_samples,
    ground_truth,
    map_poses_true_poses,
    straight_ahead,
)
from egonav.prediction.training import TrajectoryDataset  # noqa: E402


def _write_drive(root, name, positions, yaw):
    folder = root / name
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(len(positions)):
        Image.fromarray(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)).save(folder / f"{i}.jpg")
    with open(folder / "traj_data.pkl", "wb") as f:
        pickle.dump({"position": np.asarray(positions, float), "yaw": np.asarray(yaw, float)}, f)


@pytest.fixture()
def straight_drive(tmp_path):
    n = 60
    _write_drive(tmp_path, "line_0", np.column_stack([0.1 * np.arange(n), np.zeros(n)]), np.zeros(n))
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump({"metric_waypoint_spacing": 0.1}))
    return TrajectoryDataset(tmp_path)


def test_straight_ahead_is_exact_on_a_straight_drive(straight_drive):
    samples = evaluation_samples(straight_drive, seed=0)
    assert [s.frame for s in samples] == list(range(5, 60 - 21, 2))
    (row,) = evaluate_predictors(straight_drive, {"straight": straight_ahead(0.1)}, samples)
    assert row.waypoint_error_m == pytest.approx(0.0, abs=1e-6) and row.direction_error_deg == pytest.approx(0.0, abs=1e-6)
    d = np.array([s.distance for s in samples])
    assert row.distance_mae == pytest.approx(np.abs(10.5 - d).mean())  # the constant guess of the mean


def test_map_poses_with_true_poses_point_along_the_drive(straight_drive):
    samples = evaluation_samples(straight_drive, seed=1)
    (row,) = evaluate_predictors(straight_drive, {"poses": map_poses_true_poses(straight_drive)}, samples)
    assert row.waypoint_error_m == pytest.approx(0.0, abs=1e-6) and row.distance_mae is None


def test_a_rotated_predictor_is_off_by_its_rotation(straight_drive):
    samples = evaluation_samples(straight_drive, seed=2)
    angle = np.radians(30.0)

    def rotated(batch):
        ahead = np.column_stack([0.1 * np.arange(1, 6) * np.cos(angle), 0.1 * np.arange(1, 6) * np.sin(angle)])
        return None, np.repeat(ahead[None], len(batch), axis=0)

    (row,) = evaluate_predictors(straight_drive, {"rotated": rotated}, samples)
    assert row.direction_error_deg == pytest.approx(30.0)
    assert row.waypoint_error_m == pytest.approx(2 * 0.3 * np.sin(angle / 2))  # chord at the 0.3 m waypoint


def test_direction_error_ignores_samples_without_motion(tmp_path):
    n_move, n_still = 40, 40
    moving = np.column_stack([0.1 * np.arange(n_move), np.zeros(n_move)])
    jitter = np.random.default_rng(3).normal(0.0, 1e-3, (n_still, 2))  # standing still: no direction
    _write_drive(tmp_path, "stop_0", np.vstack([moving, moving[-1] + jitter]), np.zeros(n_move + n_still))
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump({"metric_waypoint_spacing": 0.1}))
    data = TrajectoryDataset(tmp_path)
    angle = np.radians(30.0)

    def rotated(batch):
        ahead = np.column_stack([0.1 * np.arange(1, 6) * np.cos(angle), 0.1 * np.arange(1, 6) * np.sin(angle)])
        return None, np.repeat(ahead[None], len(batch), axis=0)

    samples = evaluation_samples(data, seed=4)
    assert any(s.frame > n_move for s in samples)
    (row,) = evaluate_predictors(data, {"rotated": rotated}, samples)
    assert row.direction_error_deg == pytest.approx(30.0)


def test_lateral_spread_is_the_standard_deviation_of_the_predicted_y(straight_drive):
    samples = evaluation_samples(straight_drive, seed=5)

    def zigzag(batch):
        ahead = np.column_stack([0.1 * np.arange(1, 6), np.zeros(5)])
        out = np.repeat(ahead[None], len(batch), axis=0)
        out[:, :, 1] = np.where(np.arange(len(batch)) % 2, 0.1, -0.1)[:, None]
        return None, out

    rows = evaluate_predictors(straight_drive, {"zigzag": zigzag, "truth": ground_truth(straight_drive),
                                                "straight": straight_ahead(0.1)}, samples)
    acting = [s for s in samples if 2 < s.distance < 10]
    zig = np.where(np.arange(len(samples)) % 2, 0.1, -0.1)[[2 < s.distance < 10 for s in samples]]
    assert len(acting) == len(zig)
    assert rows[0].lateral_spread_m == pytest.approx(zig.std())
    assert rows[1].lateral_spread_m == pytest.approx(0.0, abs=1e-9) and rows[1].waypoint_error_m == pytest.approx(0.0, abs=1e-9)
    assert rows[2].lateral_spread_m == 0.0
