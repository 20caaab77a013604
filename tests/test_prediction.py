import math

import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.planner.direct import pd_command
from egonav.prediction.base import SubgoalQuery, WaypointPredictor
from egonav.prediction.map_poses import MapPosePredictor

IMG = np.zeros((16, 16, 3), np.uint8)


def test_map_pose_predictor_is_the_subgoal_in_the_matched_frame():
    p = MapPosePredictor()
    assert isinstance(p, WaypointPredictor)
    # matched node at (1, 1) facing +y; subgoal 0.5 m further along +y, turned 0.3 rad left
    out = p.predict(SubgoalQuery(IMG, Pose2D(1.0, 1.0, math.pi / 2), Pose2D(1.0, 1.5, math.pi / 2 + 0.3)))
    np.testing.assert_allclose(out.waypoint, [0.5, 0.0, 0.3], atol=1e-12)
    assert out.distance is None and out.waypoints.shape == (1, 3)


def test_pd_controller_hand_values():
    c = pd_command(np.array([0.05, 0.0, 0.0]), 0.2, 0.4)
    assert (c.v_mps, c.omega_radps) == (pytest.approx(0.2), 0.0)  # 0.05 / 0.25 = 0.2
    c = pd_command(np.array([0.025, 0.025]), 1.0, 10.0)
    assert c.v_mps == pytest.approx(0.1) and c.omega_radps == pytest.approx(math.pi / 4 / 0.25)
    c = pd_command(np.array([0.0, -0.1]), 0.2, 0.4)
    assert c.v_mps == 0.0 and c.omega_radps == pytest.approx(-0.4)  # sign(dy)·π/(2 DT), clipped
    c = pd_command(np.array([-0.5, 0.1]), 0.2, 10.0)
    assert c.v_mps == 0.0 and c.omega_radps == pytest.approx(math.atan(-0.2) / 0.25)  # behind: arctan, not atan2
    c = pd_command(np.array([0.0, 0.0, 0.1]), 0.2, 10.0)
    assert c.v_mps == 0.0 and c.omega_radps == pytest.approx(0.4)


def test_pd_controller_rejects_nan():
    with pytest.raises(ValueError, match="finite"):
        pd_command(np.array([np.nan, 0.0]), 0.2, 0.4)


def test_visual_compass_recovers_a_horizontal_shift():
    from egonav.prediction.map_poses import heading_offset

    rng = np.random.default_rng(0)
    reference = rng.integers(0, 255, (48, 160, 3), dtype=np.uint8)
    shifted = np.roll(reference, 10, axis=1)  # content moved 10 px right: the robot turned left
    assert heading_offset(shifted, reference, fx=80.0) == pytest.approx(math.atan2(10, 80), abs=1e-9)
    assert heading_offset(np.roll(reference, -6, axis=1), reference, fx=80.0) == pytest.approx(math.atan2(-6, 80))
    assert heading_offset(reference[:, :100], reference, fx=80.0) == 0.0


def test_compass_corrects_the_waypoint_heading():
    rng = np.random.default_rng(1)
    view = rng.integers(0, 255, (48, 160, 3), dtype=np.uint8)
    p = MapPosePredictor(fx=80.0)
    p.push(np.roll(view, 10, axis=1), 0.0)  # robot turned left of the matched view
    out = p.predict(SubgoalQuery(IMG, Pose2D(0, 0, 0), Pose2D(1.0, 0.0, 0.0), view))
    assert out.waypoint[1] < 0  # the subgoal straight ahead of the view lies to the robot's right
