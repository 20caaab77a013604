"""Velocity-aware avoidance (egonav.planner.avoidance): the time-indexed path check, people from tracks,
closing in, and backing away along the trail."""

import math

import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.params import ConfigError
from egonav.perception.moving import TrackedObstacle
from egonav.planner import PlannerConfig
from egonav.planner.avoidance import AvoidanceConfig, People, PeopleAwareness, paths_crossed, people_in_base
from egonav.planner.falco import FalcoPlanner, PlannerParams
from egonav.planner.trail import Trail

CONFIG = AvoidanceConfig(enabled=True, person_radius_m=0.3, time_slack_s=0.0, uncertainty_sigmas=0.0)
ROBOT_RADIUS = 0.18


def _straight_path(length_m: float = 3.0, spacing_m: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(1, K, 2) samples of one path straight ahead along x, and their (1, K) arc length."""
    x = np.arange(0.0, length_m + 1e-9, spacing_m)
    return np.stack([x, np.zeros_like(x)], axis=-1)[None], x[None]


def _people(position, velocity, position_sigma=0.0, velocity_sigma=0.0) -> People:
    return People(np.array([position], float), np.array([velocity], float), np.array([position_sigma]),
                  np.array([velocity_sigma]), np.array([0]))


def test_a_person_crossing_where_the_robot_will_be_then_blocks_the_path():
    # the robot at 0.5 m/s reaches x = 2 m after 4 s... with a 3 s horizon it is checked up to x = 1.5 m;
    # a person at (1, −1) walking +y at 0.5 m/s is at (1, 0) after 2 s, when the robot reaches x = 1 m
    people = _people((1.0, -1.0), (0.0, 0.5))
    assert paths_crossed(*_straight_path(), people, 0.5, 0.2, CONFIG).tolist() == [True]


def test_a_person_who_will_have_passed_does_not_block_the_path():
    # the same person, 1 m farther along: at (1, +1) after 2 s, 1 m beside the robot's sample
    people = _people((1.0, 0.0), (0.0, 0.5))
    assert paths_crossed(*_straight_path(), people, 0.5, 0.2, CONFIG).tolist() == [False]


def test_the_reach_is_the_persons_radius_plus_the_clearance():
    # a person standing 0.49 m beside the path: blocked at clearance 0.2 (0.3 + 0.2 = 0.5), not at 0.18
    people = _people((1.0, 0.49), (0.0, 0.0))
    assert paths_crossed(*_straight_path(), people, 0.5, 0.2, CONFIG).tolist() == [True]
    assert paths_crossed(*_straight_path(), people, 0.5, 0.18, CONFIG).tolist() == [False]


def test_samples_beyond_the_horizon_are_not_checked():
    # standing at x = 2.5 m: the robot gets there after 5 s at 0.5 m/s (horizon 3 s), after 2.5 s at 1 m/s
    people = _people((2.5, 0.0), (0.0, 0.0))
    assert paths_crossed(*_straight_path(), people, 0.5, 0.2, CONFIG).tolist() == [False]
    assert paths_crossed(*_straight_path(), people, 1.0, 0.2, CONFIG).tolist() == [True]


def test_the_velocity_uncertainty_widens_the_disc_with_the_lead_time():
    # 0.8 m beside the sample the robot reaches at t = 2 s: 0.3 + 0.2 + 1 × sqrt(0² + (0.2 × 2)²) = 0.9 > 0.8
    people = _people((1.0, 0.8), (0.0, 0.0), velocity_sigma=0.2)
    widened = AvoidanceConfig(enabled=True, time_slack_s=0.0, uncertainty_sigmas=1.0)
    assert paths_crossed(*_straight_path(), people, 0.5, 0.2, widened).tolist() == [True]
    assert paths_crossed(*_straight_path(), _people((1.0, 0.8), (0.0, 0.0)), 0.5, 0.2, widened).tolist() == [False]


def test_tracks_in_the_odometry_frame_are_seen_from_the_robot():
    track = TrackedObstacle(3, np.array([2.0, 1.0]), np.array([0.0, 1.0]), np.eye(4) * 0.01, 5, 0, True)
    people = people_in_base((track,), Pose2D(1.0, 1.0, math.pi / 2))  # robot at (1, 1) facing +y
    np.testing.assert_allclose(people.position, [[0.0, -1.0]], atol=1e-12)  # 1 m to its right
    np.testing.assert_allclose(people.velocity, [[1.0, 0.0]], atol=1e-12)  # walking the way it faces
    np.testing.assert_allclose(people.position_sigma_m, [0.1])
    assert people.track_id.tolist() == [3]


def test_a_person_walking_at_a_standing_robot_is_closing_in():
    awareness = PeopleAwareness(CONFIG, ROBOT_RADIUS, Trail(0.1, 0.23))
    assert awareness.closing_in(_people((2.0, 0.0), (-1.0, 0.0)))  # gap 0.32 m within 2 s
    assert not awareness.closing_in(_people((2.0, 0.0), (1.0, 0.0)))  # walking away
    assert not awareness.closing_in(_people((2.0, 1.5), (-1.0, 0.0)))  # passes 1.5 m aside


def _grid_with(points: np.ndarray):
    """A bird's-eye grid (base frame, 5 cm cells) whose obstacle cells hold ``points`` (N, 2)."""
    from egonav.geometry import GridSpec
    from egonav.perception.birdseye import OBSTACLE, BirdsEyeGrid

    spec = GridSpec.covering(0.0, 4.0, -4.0, 4.0, 0.05)
    state = np.zeros(spec.shape, dtype=np.uint8)
    ij = spec.cell_of(points)
    state[ij[:, 0], ij[:, 1]] = OBSTACLE
    return BirdsEyeGrid(spec, state, np.zeros(spec.shape), np.zeros(spec.shape))


def test_a_walking_person_becomes_a_person_and_a_post_never_does():
    from egonav.perception.synthetic_tracks import disc_surface_points

    awareness = PeopleAwareness(CONFIG, ROBOT_RADIUS, Trail(0.1, 0.23))
    post = disc_surface_points(np.array([2.0, 1.5]), 0.15, np.zeros(2))
    found = []
    for k in range(10):  # 2 s at 5 Hz, walking +y at 1 m/s from (2.5, −1.5)
        person = disc_surface_points(np.array([2.5, -1.5 + 0.2 * k]), 0.25, np.zeros(2))
        found.append(awareness.observe(_grid_with(np.vstack([post, person])), 0.2 * k, Pose2D.identity()))
    assert len(found[2]) == 0  # three updates before the tracker may call it moving, three cycles more
    people = found[-1]
    assert len(people) == 1
    np.testing.assert_allclose(people.velocity[0], [0.0, 1.0], atol=0.15)
    assert np.linalg.norm(people.position[0] - [2.5, 0.3]) < 0.25  # the visible outline's centroid


def test_backing_away_stops_once_the_allowance_is_used():
    trail = Trail(0.1, 0.23)
    awareness = PeopleAwareness(CONFIG, ROBOT_RADIUS, trail)
    for x in np.arange(0.0, 2.01, 0.1):
        trail.drove(Pose2D(float(x), 0.0, 0.0), 0.5)
    assert awareness.back_away_room_m(Pose2D(2.0, 0.0, 0.0), np.zeros((0, 3))) == pytest.approx(0.6)
    assert awareness.back_away_room_m(Pose2D(1.7, 0.0, 0.0), np.zeros((0, 3))) == pytest.approx(0.3)  # 0.3 m backed already
    assert awareness.back_away_room_m(Pose2D(1.4, 0.0, 0.0), np.zeros((0, 3))) == pytest.approx(0.0, abs=1e-9)
    awareness.drove(0.3)  # driving forward again begins a new encounter
    assert awareness.back_away_room_m(Pose2D(1.4, 0.0, 0.0), np.zeros((0, 3))) == pytest.approx(0.6)


def test_the_planner_passes_behind_a_crossing_person():
    planner = FalcoPlanner(PlannerConfig(), 90.0)
    params = PlannerParams(1.0, 2, 3.0, 0.5)
    no_points = np.zeros((0, 3))
    straight = planner.plan(no_points, np.array([2.5, 0.0]), params)
    planner.reset()
    # walking left across the robot's way 1.5 m ahead: the straight paths are where it will be
    crossing = _people((1.5, -0.8), (0.0, 0.6))
    around = planner.plan(no_points, np.array([2.5, 0.0]), params, crossing, AvoidanceConfig(enabled=True))
    assert straight.status == around.status == "path"
    assert abs(straight.path[-1, 1]) < 0.2
    assert around.path[-1, 1] < -0.15  # it bears right (about 10° over the first metre), behind the person


def test_avoidance_needs_the_refinement_grid():
    from egonav.config import preset

    config = preset("placenav-falco")
    with pytest.raises(ConfigError, match="avoidance.enabled"):
        type(config)(**{**config.__dict__, "avoidance": AvoidanceConfig(enabled=True)})
