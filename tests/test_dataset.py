import pickle

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from PIL import Image

from egonav.cli import main
from egonav.sim.dataset import DATASET_SEED_BASE, FRAME_RATE_HZ, drive


def test_export_writes_the_gnm_layout_and_resumes(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["dataset", "export", "--scenes", "1", "--per-scene", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    folder = tmp_path / f"playroom{DATASET_SEED_BASE}_0"
    with open(folder / "traj_data.pkl", "rb") as f:
        data = pickle.load(f)
    position, yaw = data["position"], data["yaw"]
    assert position.ndim == 2 and position.shape[1] == 2 and yaw.shape == (len(position),)
    frames = sorted(folder.glob("*.jpg"), key=lambda p: int(p.stem))
    assert len(frames) == len(position) and frames[0].name == "0.jpg"
    with Image.open(frames[0]) as img:
        assert img.size == (160, 120)
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    assert 0.2 / FRAME_RATE_HZ - 0.02 <= np.median(steps) <= 0.6 / FRAME_RATE_HZ + 0.02  # 0.2–0.6 m/s at 4 Hz
    info = yaml.safe_load((tmp_path / "dataset.yaml").read_text())
    assert info["metric_waypoint_spacing"] > 0 and info["trajectories"] == 1
    stamp = (folder / "traj_data.pkl").stat().st_mtime_ns
    again = runner.invoke(main, ["dataset", "export", "--scenes", "1", "--per-scene", "1", "--out", str(tmp_path)])
    assert again.exit_code == 0 and (folder / "traj_data.pkl").stat().st_mtime_ns == stamp  # kept, not redone
    assert not list(tmp_path.glob(".*writing"))


def _scene_drive(seed: int):
    from egonav.sim.collect import tour_path
    from egonav.sim.freespace import FreeSpace
    from egonav.sim.layouts import generate_scene
    from egonav.sim.robot import RobotConfig

    scene = generate_scene("apartment", DATASET_SEED_BASE + 3)
    robot = RobotConfig()
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    rng = np.random.default_rng(seed)
    path = tour_path(scene, free, rng)
    return path, drive(path, free, rng), free


def test_drives_include_recoveries_and_stay_in_free_space():
    path, poses, free = _scene_drive(0)
    assert free.is_free(poses[:, :2]).all()
    off_route = np.min(np.linalg.norm(poses[:, None, :2] - path[None], axis=2), axis=1)
    assert off_route.max() > 0.35  # at least one recovery manoeuvre beyond the 0.3 m wander
    assert np.median(off_route) < 0.3


def test_drive_heading_follows_the_motion():
    _, poses, _ = _scene_drive(1)
    motion = np.diff(poses[:, :2], axis=0)
    moving = np.linalg.norm(motion, axis=1) > 0.04
    direction = np.arctan2(motion[moving, 1], motion[moving, 0])
    error = np.angle(np.exp(1j * (direction - poses[:-1][moving, 2])))
    assert np.median(np.abs(error)) < np.radians(10)


def test_held_out_scenes_are_disjoint_from_training(tmp_path):
    from egonav.sim.dataset import HELDOUT_SEED_BASE, export_dataset

    folders = export_dataset(tmp_path, 1, trajectories_per_scene=1, held_out=True)
    assert folders[0].name == f"playroom{HELDOUT_SEED_BASE}_0"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_drives_never_jump(seed):
    _, poses, _ = _scene_drive(seed)
    steps = np.diff(poses[:, :2], axis=0)
    heading = poses[:-1, 2]
    forward = steps[:, 0] * np.cos(heading) + steps[:, 1] * np.sin(heading)
    lateral = -steps[:, 0] * np.sin(heading) + steps[:, 1] * np.cos(heading)
    assert np.abs(forward).max() < 0.6 / 4 + 0.05  # top speed at 4 Hz, plus the offset's own motion
    assert forward.min() > -0.02  # never backwards
    assert np.abs(lateral).max() < 0.05  # a diff-drive robot does not slide sideways


def test_drive_heading_changes_smoothly():
    _, poses, _ = _scene_drive(2)
    turn = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(poses[:, 2])))))
    assert turn.max() < 15.0 + 5.0  # the on-the-spot turn rate plus camera jitter: no jumps
    still = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) < 1e-9
    assert (turn[still] > 10.0).any()  # the tour reverses somewhere: the robot turns on the spot


def test_turns_in_place_rotate_in_bounded_steps():
    from egonav.sim.dataset import _turns_in_place

    poses = _turns_in_place(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi], [0.1, 0.0, np.pi]]), np.radians(15))
    assert len(poses) == 13 + 1  # 180° in twelve 15° steps, then the move
    np.testing.assert_allclose(np.degrees(np.diff(poses[:13, 2])), 15.0)
    np.testing.assert_allclose(poses[:13, :2], 0.0)
