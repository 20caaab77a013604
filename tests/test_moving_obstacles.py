"""The moving-obstacle tracker (egonav.perception.moving) on synthetic depth points with known motion."""

import numpy as np
import pytest

from egonav.perception.moving import MovingObstacleTracker, TrackerParams, cluster_points, constant_velocity_model
from egonav.perception.synthetic_tracks import disc_surface_points, walking_person_frames

DT = 0.2  # the agent's 5 Hz cycle
PERSON_RADIUS = 0.25


def _run(frames, params=None, odometry=True):
    tracker = MovingObstacleTracker(params or TrackerParams())
    tracks = ()
    for frame in frames:
        tracks = tracker.update(frame.points, frame.time_s, frame.odom_T_base if odometry else None)
    return tracks


def test_the_constant_velocity_model_hand_values():
    f, q = constant_velocity_model(0.5, 2.0)
    np.testing.assert_allclose(f @ np.array([1.0, 2.0, 0.4, -0.2]), [1.2, 1.9, 0.4, -0.2])
    # white acceleration σ = 2 over 0.5 s: var(x) = σ² dt⁴/4 = 0.0625, cov(x, vx) = σ² dt³/2 = 0.25, var(vx) = 1
    assert q[0, 0] == pytest.approx(0.0625) and q[0, 2] == pytest.approx(0.25) and q[2, 2] == pytest.approx(1.0)
    assert q[0, 1] == 0.0 and q[0, 3] == 0.0  # the axes are independent


def test_clusters_are_8_connected_cells():
    points = np.array([[0.01, 0.01], [0.11, 0.11], [0.55, 0.05], [0.56, 0.06]])  # diagonal neighbours join
    clusters = cluster_points(points, cell_m=0.1, grow_cells=0)
    assert [len(c) for c in clusters] == [2, 2]
    assert cluster_points(points, cell_m=0.1, min_points=3, grow_cells=0) == []
    assert cluster_points(np.empty((0, 2)), cell_m=0.1) == []


def test_grown_cells_join_points_two_empty_cells_apart():
    points = np.array([[0.05, 0.05], [0.35, 0.05], [0.75, 0.05]])  # 2 empty cells, then 3 empty cells
    assert [len(c) for c in cluster_points(points, cell_m=0.1, grow_cells=1)] == [2, 1]


def test_the_visible_half_of_a_disc_faces_the_viewpoint():
    points = disc_surface_points(np.array([2.0, 0.0]), 0.25, np.array([0.0, 0.0]))
    assert np.allclose(np.linalg.norm(points - [2.0, 0.0], axis=1), 0.25)
    assert points[:, 0].max() <= 2.0 + 1e-9  # the far side is hidden
    assert points[:, 0].min() == pytest.approx(1.75, abs=0.01)


def test_a_crossing_person_gets_its_velocity():
    tracks = _run(walking_person_frames((3.0, -2.0), (0.0, 1.0), frames=20))
    assert len(tracks) == 1
    track = tracks[0]
    np.testing.assert_allclose(track.velocity, [0.0, 1.0], atol=0.1)
    assert track.moving and track.speed_mps == pytest.approx(1.0, abs=0.1)
    # 1 s after the last frame (t = 3.8 s) the person's centre is at (3.0, 2.8); the track follows the centroid
    # of the visible half, 2r/π = 0.16 m nearer the robot
    assert np.linalg.norm(track.predicted_position(1.0) - [3.0, 2.8]) < 0.25


def test_the_robots_own_motion_is_removed_with_odometry():
    # a person standing still while the robot drives toward it at 0.5 m/s
    frames = walking_person_frames((4.0, 0.5), (0.0, 0.0), frames=15, robot_speed_mps=0.5)
    (track,) = _run(frames)
    assert track.speed_mps < 0.1 and not track.moving
    # without odometry the same frames show the person approaching at the robot's speed
    (relative,) = _run(frames, odometry=False)
    assert relative.velocity[0] == pytest.approx(-0.5, abs=0.1) and relative.moving


def test_noisy_points_give_an_estimate_within_its_uncertainty():
    errors, sigmas = [], []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        velocity = rng.uniform(-1.2, 1.2, 2)
        (track,) = _run(walking_person_frames((3.0, 0.0), velocity, frames=15, point_noise_m=0.02, rng=rng))
        errors.append(np.linalg.norm(track.velocity - velocity))
        sigmas.append(track.velocity_sigma_mps)
    assert np.sqrt(np.mean(np.square(errors))) < 0.15
    # the filter's stated uncertainty covers its error: within 3 σ (2-D) in nearly every run
    assert np.mean(np.array(errors) <= 3 * np.sqrt(2) * np.array(sigmas)) >= 0.9


def test_walls_are_scenery_and_are_not_tracked():
    wall = np.column_stack([np.full(60, 2.0), np.linspace(-1.5, 1.5, 60)])
    tracker = MovingObstacleTracker()
    assert tracker.update(wall, 0.0) == () and tracker.update(wall, DT) == ()


def test_two_people_keep_their_identities_when_they_pass():
    tracker = MovingObstacleTracker()
    ids = {}
    for k in range(20):
        t = k * DT
        a = disc_surface_points(np.array([3.0, -2.0 + 1.0 * t]), PERSON_RADIUS, np.zeros(2))
        b = disc_surface_points(np.array([5.0, 2.0 - 1.0 * t]), PERSON_RADIUS, np.zeros(2))
        tracks = tracker.update(np.vstack([a, b]), t)
        for track in tracks:
            ids.setdefault(track.track_id, []).append(np.sign(track.velocity[1]) if track.updates > 3 else 0)
    assert len(ids) == 2  # no track was lost or replaced by a new one
    directions = [{s for s in signs if s} for signs in ids.values()]
    assert sorted(directions, key=min) == [{-1.0}, {1.0}]  # each keeps its own direction: no swap


def test_a_track_unseen_for_too_long_is_dropped():
    tracker = MovingObstacleTracker(TrackerParams(max_missed=2))
    person = disc_surface_points(np.array([2.0, 0.0]), PERSON_RADIUS, np.zeros(2))
    tracker.update(person, 0.0)
    assert len(tracker.update(np.empty((0, 2)), 0.2)) == 1
    assert len(tracker.update(np.empty((0, 2)), 0.4)) == 1
    assert tracker.update(np.empty((0, 2)), 0.6) == ()


def test_bad_input_is_refused_by_name():
    tracker = MovingObstacleTracker()
    with pytest.raises(ValueError, match="finite"):
        tracker.update(np.array([[np.nan, 0.0]]), 0.0)
    tracker.update(np.zeros((0, 2)), 1.0)
    with pytest.raises(ValueError, match="time order"):
        tracker.update(np.zeros((0, 2)), 1.0)
    with pytest.raises(ValueError, match="gate_m"):
        TrackerParams(gate_m=0.0)
