"""Goal arrival by scan registration (egonav.localization.arrival): ICP, see-through, the arrival steps."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from egonav.geometry import CameraMount, PinholeCamera, Pose2D
from egonav.localization.arrival import GoalArrival, ScanRegistration, _icp, register_scan, scan_points, see_through
from egonav.localization.base import LocalizationConfig
from egonav.params import ConfigError

CAMERA = PinholeCamera.from_fov(64, 48, 90.0)
MOUNT = CameraMount(height_m=0.5)


def _room() -> np.ndarray:
    """An asymmetric room outline (4 × 3 m, a 0.6 m box in one corner) as 2-D points every 5 cm, in the goal
    view's frame (the view at the origin looking along +x)."""
    s = np.arange(0.0, 1.0, 0.0125)
    corners = np.array([[-1.0, -1.5], [3.0, -1.5], [3.0, 1.5], [-1.0, 1.5], [-1.0, -1.5]])
    walls = np.vstack([a + s[:, None] * (b - a) for a, b in zip(corners[:-1], corners[1:])])
    box = np.array([[2.0, 0.6], [2.6, 0.6], [2.6, 1.2], [2.0, 1.2], [2.0, 0.6]])
    return np.vstack([walls] + [a + s[::4, None] * (b - a) for a, b in zip(box[:-1], box[1:])])


def _wall_depth(distance_m: float) -> np.ndarray:
    """Planar depth of a level camera facing a wall ``distance_m`` ahead (every pixel; the rows below the
    floor fall outside the height band)."""
    return np.full((CAMERA.height, CAMERA.width), distance_m, dtype=np.float32)


def test_icp_from_the_true_pose_stays_there_and_from_beside_it_converges():
    goal = _room()
    truth = Pose2D(-0.8, 0.1, math.radians(-5))
    scan = truth.inverse().apply(goal)
    starts = np.array([truth.as_array(), truth.as_array() + [0.2, -0.15, math.radians(6)]])
    poses = _icp(scan, cKDTree(goal), starts, np.geomspace(0.6, 0.1, 15))
    assert poses[0] == pytest.approx(truth.as_array(), abs=1e-9)
    assert poses[1] == pytest.approx(truth.as_array(), abs=0.05)


def test_a_scan_from_behind_registers_to_its_pose():
    goal = _room()
    robot_in_goal = Pose2D(-1.2, 0.15, math.radians(10))
    scan = robot_in_goal.inverse().apply(goal)  # the same room seen from the robot
    reg = register_scan(scan, goal, start_distances_m=(0.0, 0.75, 1.5, 2.25),
                        start_yaws_rad=tuple(math.radians(d) for d in (-20, 0, 20)), inlier_m=0.1)
    # point-to-point ICP slides slowly along walls: a few centimetres, well within the arrival tolerance
    assert reg.robot_in_goal.as_array() == pytest.approx(robot_in_goal.as_array(), abs=0.05)
    assert reg.overlap == pytest.approx(1.0)
    assert reg.distance_m == pytest.approx(math.hypot(1.2, 0.15), abs=0.05)
    assert reg.goal_in_robot() == pytest.approx(robot_in_goal.inverse().as_array()[:2], abs=0.05)


def test_too_few_points_do_not_register():
    assert register_scan(np.zeros((5, 2)), _room(), start_distances_m=(0.0,), start_yaws_rad=(0.0,),
                         inlier_m=0.1) is None


def test_see_through_by_hand():
    # the view saw a wall 2 m ahead across its 90° view
    wall = np.stack([np.full(41, 2.0), np.linspace(-1.9, 1.9, 41)], axis=1)
    half = math.radians(45)
    nearer = np.array([[1.0, 0.0], [1.0, 0.5]])  # in front of the wall: the view looked through them
    farther = np.array([[3.0, 0.0], [2.1, 0.2]])  # behind it (within the tolerance for the second)
    outside = np.array([[0.5, 2.0], [-1.0, 0.0]])  # beside and behind the view: unknown
    assert see_through(nearer, wall, half_fov_rad=half, tolerance_m=0.2) == 1.0
    assert see_through(farther, wall, half_fov_rad=half, tolerance_m=0.2) == 0.0
    assert see_through(outside, wall, half_fov_rad=half, tolerance_m=0.2) == 0.0
    assert see_through(np.vstack([nearer, farther]), wall, half_fov_rad=half, tolerance_m=0.2) == 0.5


def test_scan_points_of_a_wall_lie_on_it_one_per_cell():
    scan = scan_points(_wall_depth(2.0), CAMERA, MOUNT, min_height_m=0.05, max_height_m=1.0, max_range_m=5.0,
                       cell_m=0.05, stride=1)
    assert scan[:, 0] == pytest.approx(2.025)  # the centre of the cell [2.00, 2.05)
    assert len(np.unique(scan, axis=0)) == len(scan)
    assert scan[:, 1].min() < -1.9 and scan[:, 1].max() > 1.9  # across the 90° view: ±2 m at 2 m


def _arrival(**overrides) -> GoalArrival:
    return GoalArrival(LocalizationConfig(**overrides), CAMERA, MOUNT, min_height_m=0.05, max_height_m=1.0,
                       turn_rate_radps=1.0, control_period_s=0.2)


def test_the_goal_view_itself_is_arrival_once_a_second_view_agrees():
    arrival = _arrival()
    first = arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity())
    assert first.action == "home" and first.goal_xy == pytest.approx([0.0, 0.0], abs=1e-6)  # not yet confirmed
    second = arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity())
    assert second.action == "stop" and second.registration.distance_m == pytest.approx(0.0, abs=1e-6)
    single = _arrival(arrival_confirmations=1)
    assert single.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "stop"


def test_a_registration_that_disagrees_with_the_last_one_is_no_confirmation():
    arrival = _arrival()
    registrations = iter([ScanRegistration(Pose2D(0.0, 0.0, 0.0), 0.9, 0.02),  # at the goal view
                          ScanRegistration(Pose2D(0.0, 0.0, 0.0), 0.9, 0.02)])
    arrival.register = lambda *args: next(registrations)
    assert arrival.step(None, None, goal_view=7, odometry=Pose2D.identity()).action == "home"
    # the same registration, but odometry says the robot moved 0.6 m: the two disagree on where the goal is
    assert arrival.step(None, None, goal_view=7, odometry=Pose2D(0.6, 0.0, 0.0)).action == "home"


def test_a_cycle_without_a_registration_breaks_the_confirmation():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    assert arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
    assert arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "search"
    assert arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
    assert arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "stop"


def test_a_wall_one_metre_farther_than_in_the_goal_view_homes_one_metre_toward_it():
    step = _arrival().step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity())
    assert step.action == "home"
    assert step.goal_xy[0] == pytest.approx(1.0, abs=0.02)  # a lone wall fixes the distance to it, not the side


def test_without_a_registration_it_searches_a_full_turn_then_counts_the_match_as_wrong():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    actions = [arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()) for _ in range(33)]
    assert [a.action for a in actions[:32]] == ["search"] * 32  # 32 cycles × 0.2 s × 1 rad/s ≥ 2π
    assert actions[0].omega_radps == 1.0
    assert actions[32].action == "lost"


def test_the_arrival_is_given_up_after_its_timeout():
    arrival = _arrival(arrival_timeout_s=1.0)
    actions = [arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action for _ in range(6)]
    assert actions == ["home"] * 5 + ["lost"]
    arrival.reset()
    assert arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"


def test_the_paper_rule_is_a_choice_of_the_configuration():
    assert LocalizationConfig().arrival == "registration"
    assert LocalizationConfig(arrival="tracker").arrival == "tracker"
    with pytest.raises(ConfigError, match="arrival"):
        LocalizationConfig(arrival="guess")


def test_a_registered_goal_is_carried_by_odometry_through_views_that_do_not_register():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    first = arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D(5.0, 1.0, 0.0))
    assert first.action == "home"
    gx, gy = first.goal_xy
    turned = arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(5.0, 1.0, math.pi / 2))
    assert turned.action == "home" and turned.goal_xy == pytest.approx([gy, -gx])
    there = Pose2D(5.0 + gx - 0.4, 1.0 + gy, 0.0)  # 0.4 m before the goal view by odometry
    assert arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=there).action == "search"  # not seen: look
    assert arrival.step(_wall_depth(2.4), _wall_depth(2.0), goal_view=7, odometry=there).action == "home"
    assert arrival.step(_wall_depth(2.4), _wall_depth(2.0), goal_view=7, odometry=there).action == "stop"  # confirmed


def test_at_the_goal_position_it_first_faces_the_way_the_goal_view_looked():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    assert arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
    left = arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, math.pi / 2))  # there, 90° off
    assert left.action == "search" and left.omega_radps == -1.0  # back toward the goal view's heading
    slightly = arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, 0.1))
    assert slightly.omega_radps == pytest.approx(-0.5)  # the last part of the turn in one cycle
    faced = [arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, 0.0)) for _ in range(33)]
    assert [a.action for a in faced] == ["search"] * 32 + ["lost"]  # facing took nothing from the search's turn


def test_once_faced_without_a_registration_the_search_turns_on_from_the_goal_heading():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    assert arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
    faced = arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, 0.0))
    assert faced.action == "search" and faced.omega_radps == 1.0  # faced and nothing registers: the search turn
    # one search cycle later the robot is 0.2 rad off the heading: the facing turn would take it back, for ever
    on = arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, 0.2))
    assert on.action == "search" and on.omega_radps == 1.0
    across = _arrival()  # the heading across ±π: 0.1 rad to turn, not 2π − 0.1
    assert across.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D(0.0, 0.0, 3.1)).action == "home"
    wrapped = across.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(-1.0, 0.0, 3.1 - 2 * math.pi + 0.1))
    assert wrapped.omega_radps == pytest.approx(-0.5)


def test_the_search_turns_on_the_way_the_facing_turn_went():
    arrival = _arrival()
    blind = np.full((CAMERA.height, CAMERA.width), np.nan, dtype=np.float32)
    assert arrival.step(_wall_depth(3.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
    assert arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, 0.2)).omega_radps == -1.0
    # faced: turning back counter-clockwise would return to the views it came from, cycle after cycle
    searches = [arrival.step(blind, _wall_depth(2.0), goal_view=7, odometry=Pose2D(1.0, 0.0, -0.2 * k))
                for k in range(3)]
    assert [(a.action, a.omega_radps) for a in searches] == [("search", -1.0)] * 3


def test_an_unconfirmed_registration_at_the_goal_turns_toward_its_heading_for_the_confirming_view():
    arrival = _arrival()
    # the robot stands 0.15 m beside the goal view, turned 0.3 rad left of its heading: within the tolerance
    at_goal = ScanRegistration(Pose2D(0.0, 0.15, 0.3), 0.8, 0.03)
    arrival.register = lambda *args: at_goal
    first = arrival.step(None, None, goal_view=7, odometry=Pose2D.identity())
    assert first.action == "search" and first.omega_radps == -1.0  # not "home" toward a point 0.15 m beside it
    assert first.registration is at_goal
    facing = ScanRegistration(Pose2D(0.0, 0.15, 0.1), 0.9, 0.03)  # the same place, seen 0.2 rad further right
    arrival.register = lambda *args: facing
    assert arrival.step(None, None, goal_view=7, odometry=Pose2D(0.0, 0.0, -0.2)).action == "stop"  # confirmed


def test_a_registration_that_contradicts_a_better_one_is_not_believed():
    arrival = _arrival()
    registrations = iter([ScanRegistration(Pose2D(-1.0, 0.0, 0.0), 0.9, 0.02),  # the goal view 1 m ahead
                          ScanRegistration(Pose2D(0.3, 0.0, 0.0), 0.6, 0.02)])  # 0.3 m behind it: a stop if believed
    arrival.register = lambda *args: next(registrations)
    first = arrival.step(None, None, goal_view=7, odometry=Pose2D.identity())
    assert first.action == "home" and first.goal_xy == pytest.approx([1.0, 0.0])
    second = arrival.step(None, None, goal_view=7, odometry=Pose2D.identity())
    assert second.action == "home" and second.registration is None and second.goal_xy == pytest.approx([1.0, 0.0])


def test_a_reset_forgets_the_goal_scans_of_the_last_map():
    arrival = _arrival(arrival_confirmations=1)
    assert arrival.step(_wall_depth(2.0), _wall_depth(2.0), goal_view=7, odometry=Pose2D.identity()).action == "stop"
    arrival.reset()  # the next episode's map: its view 7 looks at a wall 1 m farther
    assert arrival.step(_wall_depth(2.0), _wall_depth(3.0), goal_view=7, odometry=Pose2D.identity()).action == "home"
