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
    assert info["metric_waypoint_spacing"] > 0 and info["trajectories"] == 1 and info["drive_style"] == "tour"
    stamp = (folder / "traj_data.pkl").stat().st_mtime_ns
    again = runner.invoke(main, ["dataset", "export", "--scenes", "1", "--per-scene", "1", "--out", str(tmp_path)])
    assert again.exit_code == 0 and (folder / "traj_data.pkl").stat().st_mtime_ns == stamp  # kept, not redone
    assert not list(tmp_path.glob(".*writing"))


def _scene_drive(seed: int, swerving: bool = False):
    from egonav.sim.collect import tour_path
    from egonav.sim.freespace import FreeSpace
    from egonav.sim.layouts import generate_scene
    from egonav.sim.robot import RobotConfig

    scene = generate_scene("apartment", DATASET_SEED_BASE + 3)
    robot = RobotConfig()
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    rng = np.random.default_rng(seed)
    path = tour_path(scene, free, rng)
    return path, drive(path, free, rng, swerving=swerving), free


@pytest.mark.parametrize("swerving", [False, True])
def test_drives_include_recoveries_and_stay_in_free_space(swerving):
    path, poses, free = _scene_drive(0, swerving)
    assert free.is_free(poses[:, :2]).all()
    off_route = np.min(np.linalg.norm(poses[:, None, :2] - path[None], axis=2), axis=1)
    assert off_route.max() > 0.35  # at least one recovery manoeuvre beyond the 0.3 m wander
    assert np.median(off_route) < 0.3


@pytest.mark.parametrize("swerving", [False, True])
def test_drive_heading_follows_the_motion(swerving):
    _, poses, _ = _scene_drive(1, swerving)
    motion = np.diff(poses[:, :2], axis=0)
    moving = np.linalg.norm(motion, axis=1) > 0.04
    direction = np.arctan2(motion[moving, 1], motion[moving, 0])
    error = np.angle(np.exp(1j * (direction - poses[:-1][moving, 2])))
    assert np.median(np.abs(error)) < np.radians(10)


def test_held_out_scenes_are_disjoint_from_training(tmp_path):
    from egonav.sim.dataset import HELDOUT_SEED_BASE, export_dataset

    folders = export_dataset(tmp_path, 1, trajectories_per_scene=1, held_out=True)
    assert folders[0].name == f"playroom{HELDOUT_SEED_BASE}_0"


@pytest.mark.parametrize("seed, swerving", [(0, False), (1, False), (2, False), (0, True), (1, True)])
def test_drives_never_jump(seed, swerving):
    _, poses, _ = _scene_drive(seed, swerving)
    steps = np.diff(poses[:, :2], axis=0)
    heading = poses[:-1, 2]
    forward = steps[:, 0] * np.cos(heading) + steps[:, 1] * np.sin(heading)
    lateral = -steps[:, 0] * np.sin(heading) + steps[:, 1] * np.cos(heading)
    assert np.abs(forward).max() < 0.6 / 4 + 0.05  # top speed at 4 Hz, plus the offset's own motion
    assert forward.min() > -0.02  # never backwards
    assert np.abs(lateral).max() < 0.05  # a diff-drive robot does not slide sideways


@pytest.mark.parametrize("swerving", [False, True])
def test_drive_heading_changes_smoothly(swerving):
    _, poses, _ = _scene_drive(2, swerving)
    turn = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(poses[:, 2])))))
    assert turn.max() < 15.0 + 5.0  # the on-the-spot turn rate plus camera jitter: no jumps
    still = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) < 1e-9
    assert (turn[still] > 10.0).any()  # the tour reverses somewhere: the robot turns on the spot


def _turning_angles(poses: np.ndarray) -> np.ndarray:
    """Bearing (°) of the position 3 frames ahead in each frame's robot frame, where the robot moves."""
    from egonav.geometry import Pose2D

    ahead = np.array([Pose2D(*poses[i]).inverse().apply(poses[i + 3, :2]) for i in range(len(poses) - 3)])
    moving = np.linalg.norm(ahead, axis=1) >= 0.1
    return np.degrees(np.arctan2(ahead[moving, 1], ahead[moving, 0]))


def test_swerving_drives_steer_far_more_than_tours():
    tour, swerving = _turning_angles(_scene_drive(0)[1]), _turning_angles(_scene_drive(0, True)[1])
    assert np.mean(np.abs(tour) > 15.0) < 0.05
    turning = swerving[np.abs(swerving) > 15.0]
    assert len(turning) > 0.1 * len(swerving)
    assert (turning > 0).any() and (turning < 0).any()  # both ways


def test_export_refuses_to_mix_drive_styles(tmp_path):
    from egonav.sim.dataset import export_dataset

    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump({"name": "egonav_sim", "trajectories": 1}))
    with pytest.raises(ValueError, match="holds 'tour' drives"):
        export_dataset(tmp_path, 1, trajectories_per_scene=1, swerving=True)


def _open_space():
    from egonav.geometry import GridSpec
    from egonav.sim.freespace import FreeSpace

    shape = (200, 200)  # 10 m × 10 m around the origin, no obstacle
    return FreeSpace(GridSpec(-5.0, -5.0, 0.05, *shape), np.zeros(shape, dtype=bool), np.full(shape, 10.0),
                     np.ones(shape, dtype=bool), 0.2)


def test_pursuit_steers_back_onto_the_route():
    from egonav.sim.dataset import _pursuit_step

    reference = np.column_stack([np.arange(0.0, 4.0, 0.02), np.zeros(200)])  # the x axis
    state = np.array([0.0, 0.3, 0.0])  # 0.3 m to the left, parallel to it
    moved, near, blocked = _pursuit_step(state, 0, 0.4, 0.0, reference, _open_space())
    # look-ahead point (0.5, 0): bearing −31.0°, v = 0.4·cos, w = 2·v·sin(bearing)/0.5 m
    bearing = np.arctan2(-0.3, 0.5)
    assert not blocked and near == 0
    np.testing.assert_allclose(moved[2], 2 * 0.4 * np.cos(bearing) * np.sin(bearing) / 0.5 / 20, rtol=1e-9)
    assert moved[0] > 0 and moved[1] < 0.3  # forward and towards the route


def test_pursuit_turns_on_the_spot_where_the_route_is_behind():
    from egonav.sim.dataset import _pursuit_step

    reference = np.column_stack([np.arange(0.0, -4.0, -0.02), np.zeros(200)])  # behind the robot
    state = np.array([0.0, 0.0, 0.1])
    moved, _, _ = _pursuit_step(state, 0, 0.4, 0.0, reference, _open_space())
    np.testing.assert_allclose(moved[:2], 0.0)
    np.testing.assert_allclose(moved[2], 0.1 + np.radians(60.0) / 20)  # the shorter way round, 60°/s


def test_turns_in_place_rotate_in_bounded_steps():
    from egonav.sim.dataset import _turns_in_place

    poses = _turns_in_place(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi], [0.1, 0.0, np.pi]]), np.radians(15))
    assert len(poses) == 13 + 1  # 180° in twelve 15° steps, then the move
    np.testing.assert_allclose(np.degrees(np.diff(poses[:13, 2])), 15.0)
    np.testing.assert_allclose(poses[:13, :2], 0.0)
