"""The social-force walkers (egonav.sim.crowd) in an empty 8 m × 4 m room."""

import numpy as np
import pytest
from scipy.ndimage import distance_transform_edt

from egonav.geometry import GridSpec
from egonav.sim.crowd import Crowd, CrowdParams, Walker
from egonav.sim.freespace import FreeSpace

DT = 0.02  # the simulator's collision sub-step
ROBOT_RADIUS = 0.2
CONTACT = ROBOT_RADIUS + CrowdParams().person_radius_m


def _free_space(door_width_m: float | None = None) -> FreeSpace:
    """The 8 m × 4 m room; with ``door_width_m`` a wall across it at x = 4 m with a door of that width at y = 2 m."""
    res = 0.05
    grid = GridSpec.covering(0.0, 8.0, 0.0, 4.0, res)
    occupied = np.zeros(grid.shape, dtype=bool)
    occupied[0, :] = occupied[-1, :] = occupied[:, 0] = occupied[:, -1] = True
    if door_width_m is not None:
        centres = grid.centre_of(np.argwhere(np.ones(grid.shape, dtype=bool))).reshape(*grid.shape, 2)
        wall = (np.abs(centres[..., 0] - 4.0) < 0.05) & (np.abs(centres[..., 1] - 2.0) > door_width_m / 2)
        occupied |= wall
    clearance = distance_transform_edt(~occupied, sampling=res) - res / 2
    clearance[occupied] = 0.0
    return FreeSpace(grid, occupied, clearance, clearance > ROBOT_RADIUS, ROBOT_RADIUS)


@pytest.fixture(scope="module")
def room():
    return _free_space()


def _walk(crowd, seconds, robot=(100.0, 100.0)):
    """Positions (T, P, 2) over ``seconds`` with the robot standing at ``robot`` (far away by default)."""
    return np.stack([crowd.step(DT, np.asarray(robot), ROBOT_RADIUS).copy() for _ in range(int(seconds / DT))])


def test_the_first_step_from_rest_is_the_driving_force_alone(room):
    crowd = Crowd((Walker((2.0, 2.0), (2.0, 2.0), (6.0, 2.0), 1.0),), room)
    crowd.step(DT, np.array([100.0, 100.0]), ROBOT_RADIUS)
    # (v0 e − 0) / τ · dt = 1.0 / 0.5 · 0.02 = 0.04 m/s along +x; the walls 1.75 m away push by < 1e-3
    np.testing.assert_allclose(crowd.velocities[0], [0.04, 0.0], atol=1e-3)


def test_a_walker_reaches_its_goal_pauses_and_walks_back(room):
    crowd = Crowd((Walker((1.0, 2.0), (1.0, 2.0), (5.0, 2.0), 1.0, pause_s=1.0),), room)
    track = _walk(crowd, 10.0)[:, 0]
    at_b = np.flatnonzero(np.linalg.norm(track - [5.0, 2.0], axis=1) < 0.4)
    assert at_b.size and at_b[0] * DT < 5.0  # 4 m at 1 m/s, after speeding up
    back_at_a = np.flatnonzero(np.linalg.norm(track[at_b[0]:] - [1.0, 2.0], axis=1) < 0.4)
    assert back_at_a.size and (at_b[0] + back_at_a[0]) * DT > at_b[0] * DT + 4.0  # 1 s pause, 4 m back
    speeds = np.linalg.norm(np.diff(track, axis=0), axis=1) / DT
    assert speeds.max() <= 1.3 * 1.0 + 1e-6  # the model's maximal speed


def test_an_attentive_walker_never_touches_a_robot_standing_in_its_way_and_walks_on(room):
    crowd = Crowd((Walker((1.0, 2.0), (1.0, 2.0), (7.0, 2.0), 1.2),), room)
    track = _walk(crowd, 14.0, robot=(4.0, 2.0))[:, 0]
    assert np.linalg.norm(track - [4.0, 2.0], axis=1).min() > CONTACT
    assert (np.linalg.norm(track - [7.0, 2.0], axis=1) < 0.4).any()  # it walked around to its goal


def test_an_inattentive_walker_walks_into_the_robot(room):
    crowd = Crowd((Walker((1.0, 2.0), (1.0, 2.0), (7.0, 2.0), 1.2, attentive=False),), room)
    track = _walk(crowd, 6.0, robot=(4.0, 2.0))[:, 0]
    assert np.linalg.norm(track - [4.0, 2.0], axis=1).min() < CONTACT


def test_two_walkers_meeting_head_on_pass_without_overlapping(room):
    crowd = Crowd((Walker((1.0, 2.05), (1.0, 2.05), (7.0, 2.05), 1.0),
                   Walker((7.0, 1.95), (7.0, 1.95), (1.0, 1.95), 1.0)), room)
    track = _walk(crowd, 9.0)
    gap = np.linalg.norm(track[:, 0] - track[:, 1], axis=1)
    assert gap.min() > 2 * CrowdParams().person_radius_m
    assert track[-1, 0, 0] > 5.5 and track[-1, 1, 0] < 2.5  # both got past


def test_walkers_stay_clear_of_the_walls(room):
    crowd = Crowd((Walker((1.0, 0.4), (1.0, 0.4), (7.0, 3.6), 1.4),), room)  # a diagonal along the walls
    track = _walk(crowd, 10.0)[:, 0]
    cells = room.grid.cell_of(track)
    assert room.clearance_m[cells[:, 0], cells[:, 1]].min() > CrowdParams().person_radius_m


def test_a_walker_walks_through_a_door_to_the_next_room():
    # the layouts' 0.95 m doors: the walls' push at the jambs must not hold a walker back
    crowd = Crowd((Walker((1.0, 1.5), (1.0, 1.5), (7.0, 2.5), 0.8),), _free_space(door_width_m=0.95))
    track = _walk(crowd, 14.0)[:, 0]
    assert (np.linalg.norm(track - [7.0, 2.5], axis=1) < CrowdParams().goal_reached_m).any()


def test_a_walker_reaches_a_goal_near_a_wall(room):
    # 0.35 m from the wall at y = 0 (its face at 0.05 m): nearer than the walls' push lets anyone stand idle
    crowd = Crowd((Walker((4.0, 2.0), (4.0, 2.0), (4.0, 0.4), 0.6),), room)
    track = _walk(crowd, 6.0)[:, 0]
    assert (np.linalg.norm(track - [4.0, 0.4], axis=1) < CrowdParams().goal_reached_m).any()


def test_a_walker_whose_way_stays_blocked_turns_back(room):
    # an attentive walker meets a robot standing in the middle of a 1 m gap it will not squeeze through
    blocked = _free_space(door_width_m=1.0)
    crowd = Crowd((Walker((2.0, 2.0), (1.0, 2.0), (7.0, 2.0), 1.0),), blocked)
    track = _walk(crowd, 10.0, robot=(4.0, 2.0))[:, 0]
    assert track[:, 0].max() < 4.0  # never past the robot
    assert (np.linalg.norm(track - [1.0, 2.0], axis=1) < CrowdParams().goal_reached_m).any()  # walked back to a
    assert np.linalg.norm(track - [4.0, 2.0], axis=1).min() > CONTACT


def test_the_same_walkers_walk_the_same_way_after_a_reset(room):
    crowd = Crowd((Walker((1.0, 2.0), (1.0, 2.0), (7.0, 2.0), 1.2),), room)
    first = _walk(crowd, 3.0, robot=(4.0, 2.0))
    crowd.reset()
    np.testing.assert_array_equal(_walk(crowd, 3.0, robot=(4.0, 2.0)), first)
