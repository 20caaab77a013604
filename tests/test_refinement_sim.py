"""Refinement on simulator views, with the default depth ground-plane segmenter."""

import math

import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.perception import PerceptionConfig
from egonav.perception.birdseye import birdseye_grid
from egonav.perception.ground_plane import GroundPlaneSegmenter
from egonav.perception.sim_labels import SimLabelSegmenter
from egonav.refinement import RefinementConfig, refine_waypoint
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Box, Scene, Semantic, WallPlan

ROBOT = RobotConfig()
MATS = {"floor": {"kind": "floor-tile", "colors": [[90, 80, 70], [110, 100, 90]], "seed": 1},
        "wall": {"kind": "wall-paint", "colors": [[180, 180, 170], [200, 200, 190]], "seed": 2},
        "door": {"kind": "door-wood", "colors": [[120, 80, 40], [140, 100, 60]], "seed": 3}}


def _scene(plan: WallPlan, floor: tuple[float, float, float, float]) -> Scene:
    x0, y0, x1, y1 = floor
    boxes = [Box(((x0 + x1) / 2, (y0 + y1) / 2, -0.01), ((x1 - x0) / 2, (y1 - y0) / 2, 0.01), 0.0, Semantic.FLOOR,
                 "floor")] + plan.boxes("wall", "door")
    return Scene("test", 0, tuple(boxes), np.array([floor]), np.array([floor]), MATS)


def _perceive(scene):
    view = MujocoRenderer(scene, ROBOT).render(np.zeros(3))
    cfg = PerceptionConfig()
    seg = GroundPlaneSegmenter(ROBOT.camera(), ROBOT.mount(), cfg).segment(view.rgb, view.depth)
    return view, seg, birdseye_grid(seg, view.depth, ROBOT.camera(), ROBOT.mount(), cfg)


@pytest.fixture(scope="module")
def doorway():
    plan = WallPlan()
    plan.add_line("v", 2.5, -5.0, 5.0)
    plan.add_opening("v", 2.5, 0.3, 1.0)  # posts at y = −0.2 and 0.8
    return _perceive(_scene(plan, (-1.0, -5.0, 6.0, 5.0)))


def test_ground_plane_segmentation_agrees_with_the_labels(doorway):
    view, seg, _ = doorway
    floor = view.labels == Semantic.FLOOR
    iou = (seg.traversable & floor).sum() / (seg.traversable | floor).sum()
    assert iou > 0.9, iou
    labels = SimLabelSegmenter()
    np.testing.assert_array_equal(labels.segment(view.rgb, view.depth, labels=view.labels).traversable, floor & np.isfinite(view.depth))


def test_a_waypoint_on_the_door_frame_moves_into_the_opening(doorway):
    view, seg, grid = doorway
    on_post = np.array([2.45, -0.2, 0.0])
    subgoal = np.array([4.0, 0.3])
    result = refine_waypoint(on_post, seg, view.depth, grid, Pose2D(0, 0, 0), Pose2D(*subgoal, 0.0), RefinementConfig())
    assert result.reason is None and not result.kept_prediction
    assert result.clearance_m > 0.6  # off the frame, in free space (ŵ sits on the post)
    # and lined up with the opening: the straight run from w* to the subgoal crosses the wall line (x = 2.5)
    # inside the 1 m opening with the robot's radius to spare on both sides
    x, y, _ = result.w_star
    t = (2.5 - x) / (subgoal[0] - x)
    crossing = y + t * (subgoal[1] - y)
    assert -0.2 + ROBOT.radius_m < crossing < 0.8 - ROBOT.radius_m, (result.w_star, crossing)


def test_a_straight_ahead_waypoint_at_a_sharp_turn_turns_toward_the_subgoal():
    # a corridor 1.6 m wide along x, ending in a wall 1.3 m ahead; it turns left into a leg x ∈ [−0.3, 1.3]
    plan = WallPlan()
    plan.add_line("h", -0.8, -3.0, 1.3)
    plan.add_line("v", 1.3, -0.8, 4.0)
    plan.add_line("h", 0.8, -3.0, -0.3)
    plan.add_line("v", -0.3, 0.8, 4.0)
    view, seg, grid = _perceive(_scene(plan, (-3.0, -0.8, 1.3, 4.0)))
    straight = np.array([1.0, 0.0, 0.0])  # toward the end wall
    subgoal = Pose2D(0.5, 2.0, math.pi / 2)  # up the left leg
    result = refine_waypoint(straight, seg, view.depth, grid, Pose2D(0, 0, 0), subgoal, RefinementConfig())
    assert result.reason is None and not result.kept_prediction
    heading = math.degrees(math.atan2(result.w_star[1], result.w_star[0]))
    assert heading > 30.0, result.w_star
    best = int(np.argmin(result.total))
    assert result.energies[best, 1] < result.energies[0, 1]  # more coherent with Γ than ŵ
