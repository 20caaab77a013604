"""The odometry trail: how far the robot may reverse over ground it has just driven."""

import math

import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.planner import PlannerConfig
from egonav.planner.trail import BackOff, Trail, reverse_clearance_m

NOTHING = np.zeros((0, 3))  # no obstacle point known
CLEARANCE = 0.23


def _driven(xs, tolerance_m=0.1) -> Trail:
    trail = Trail(tolerance_m, CLEARANCE)
    for x in xs:
        trail.drove(Pose2D(float(x), 0.0, 0.0), 0.5)
    return trail


def test_no_trail_gives_no_room():
    assert Trail(0.1, CLEARANCE).room_behind_m(Pose2D(0.0, 0.0, 0.0), 1.0, NOTHING) == 0.0


def test_reversing_along_the_way_it_came_is_allowed_up_to_the_limit():
    trail = _driven(np.arange(0.0, 1.01, 0.1))
    assert trail.room_behind_m(Pose2D(1.0, 0.0, 0.0), 0.6, NOTHING) == pytest.approx(0.6)
    assert trail.room_behind_m(Pose2D(1.0, 0.0, 0.0), 0.25, NOTHING) == pytest.approx(0.25)


def test_the_room_ends_where_the_trail_began():
    trail = _driven(np.arange(0.0, 0.31, 0.1))  # 0.3 m driven: the way back ends there, within the tolerance
    assert 0.3 - 1e-9 <= trail.room_behind_m(Pose2D(0.3, 0.0, 0.0), 1.0, NOTHING) <= 0.4 + 1e-9


def test_facing_across_the_trail_leaves_it_within_one_tolerance():
    trail = _driven(np.arange(0.0, 1.01, 0.1))
    assert trail.room_behind_m(Pose2D(1.0, 0.0, math.pi / 2), 0.6, NOTHING) <= 0.1 + 1e-9


def test_cycles_that_did_not_drive_forward_add_nothing():
    trail = Trail(0.1, CLEARANCE)
    for x in np.arange(0.0, 1.01, 0.1):
        trail.drove(Pose2D(float(x), 0.0, 0.0), -0.2)  # reversing
        trail.drove(Pose2D(float(x), 0.0, 0.0), 0.0)  # standing
    assert trail.room_behind_m(Pose2D(1.0, 0.0, 0.0), 0.6, NOTHING) == 0.0


def test_reset_forgets_the_trail():
    trail = _driven(np.arange(0.0, 1.01, 0.1))
    trail.reset()
    assert trail.room_behind_m(Pose2D(1.0, 0.0, 0.0), 0.6, NOTHING) == 0.0


def test_only_the_last_seconds_are_kept():
    trail = Trail(0.1, CLEARANCE, trail_s=1.0, control_period_s=0.2)  # five positions
    for x in np.arange(0.0, 2.01, 0.1):
        trail.drove(Pose2D(float(x), 0.0, 0.0), 0.5)
    assert 0.4 - 1e-9 <= trail.room_behind_m(Pose2D(2.0, 0.0, 0.0), 1.0, NOTHING) <= 0.5 + 1e-9  # 1.6…2.0 kept


CORNER = PlannerConfig(corner_returns=2, back_off_m=0.3, back_off_speed_mps=0.15)


def test_a_robot_blocked_again_after_each_turn_back_toward_the_waypoint_backs_off():
    back_off = BackOff(CORNER, _driven(np.arange(0.0, 1.01, 0.1)), 0.2)
    here = Pose2D(1.0, 0.0, 0.0)
    statuses = ["blocked", "blocked", "turn", "turn", "blocked", "turn"]  # escape, turn back: blocked again (1)
    assert [back_off.step(s, here, NOTHING) for s in statuses] == [None] * 6
    assert back_off.step("blocked", here, NOTHING) == pytest.approx(0.15)  # and again (2): cornered


def test_an_escape_turn_that_opens_a_path_is_no_corner():
    back_off = BackOff(CORNER, _driven(np.arange(0.0, 1.01, 0.1)), 0.2)
    here = Pose2D(1.0, 0.0, 0.0)
    statuses = ["blocked"] * 10 + ["path", "turn", "blocked", "path", "turn", "blocked", "path"]
    assert [back_off.step(s, here, NOTHING) for s in statuses] == [None] * len(statuses)


def test_the_back_off_goes_on_until_its_distance_is_reversed():
    back_off = BackOff(CORNER, _driven(np.arange(0.0, 1.01, 0.1)), 0.2)
    for status in ["blocked", "turn", "blocked", "turn"]:
        back_off.step(status, Pose2D(1.0, 0.0, 0.0), NOTHING)
    assert back_off.step("blocked", Pose2D(1.0, 0.0, 0.0), NOTHING) == pytest.approx(0.15)
    assert back_off.step("path", Pose2D(0.85, 0.0, 0.0), NOTHING) == pytest.approx(0.15)  # a free path does not end it
    assert back_off.step("turn", Pose2D(0.70, 0.0, 0.0), NOTHING) is None  # 0.3 m reversed: plan from here
    assert back_off.step("blocked", Pose2D(0.70, 0.0, 0.0), NOTHING) is None  # and count afresh


def test_no_trail_behind_means_no_back_off():
    back_off = BackOff(CORNER, Trail(0.1, CLEARANCE), 0.2)
    assert [back_off.step(s, Pose2D(1.0, 0.0, 0.0), NOTHING) for s in ["blocked", "turn"] * 4] == [None] * 8


def test_back_off_zero_never_reverses():
    back_off = BackOff(PlannerConfig(back_off_m=0.0), _driven(np.arange(0.0, 1.01, 0.1)), 0.2)
    assert [back_off.step(s, Pose2D(1.0, 0.0, 0.0), NOTHING) for s in ["blocked", "turn"] * 5] == [None] * 10


def test_reverse_clearance_is_the_gap_behind_the_disc():
    assert reverse_clearance_m(np.array([[-0.5, 0.0]]), 0.2) == pytest.approx(0.3)  # straight behind
    assert reverse_clearance_m(np.array([[-0.5, 0.12]]), 0.2) == pytest.approx(0.5 - 0.16)  # 0.2² − 0.12² = 0.16²
    assert reverse_clearance_m(np.array([[-0.5, 0.2], [0.1, 0.0], [-0.1, -0.3]]), 0.2) == math.inf  # beside, ahead
    assert reverse_clearance_m(np.array([[-0.05, 0.1]]), 0.2) == 0.0  # within the disc already


def test_the_way_back_ends_before_an_obstacle_behind_even_on_the_trail():
    trail = _driven(np.arange(0.0, 1.01, 0.1))  # 1 m of trail behind the robot at x = 1
    table_edge = np.array([[-0.4, 0.15, 0.4]])  # base frame: 0.4 m behind, 0.15 m to the left
    assert trail.room_behind_m(Pose2D(1.0, 0.0, 0.0), 0.6, table_edge) == pytest.approx(0.4 - math.sqrt(0.23**2 - 0.15**2))


def test_a_cornered_robot_with_an_obstacle_just_behind_does_not_back_off():
    back_off = BackOff(CORNER, _driven(np.arange(0.0, 1.01, 0.1)), 0.2)
    behind = np.array([[-0.24, 0.0, 0.3]])  # 1 cm of room: less than one cycle's 3 cm reverse
    assert [back_off.step(s, Pose2D(1.0, 0.0, 0.0), behind) for s in ["blocked", "turn"] * 4] == [None] * 8
