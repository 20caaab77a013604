"""The weight-free default predictor: the subgoal node's stored pose in the robot's frame.

The robot is assumed at the matched node's position; its heading is the matched view's recorded heading
corrected by a visual compass: the horizontal image shift that best aligns the current frame's column
profile of vertical edges with the matched view's (± a quarter of the image width), turned into an angle
with the focal length. ŵ is then the subgoal pose expressed in that frame.

Known failure modes: it ignores the robot's lateral offset from the route (it steers parallel to the
route, not back onto it); it sees no obstacles (it relies on the refinement and the planner for those);
the compass fails on textureless or repetitive views and beyond ±22° (90° field of view); its waypoint
is only as good as localization.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from egonav.geometry import Pose2D
from egonav.prediction.base import SubgoalQuery, WaypointPrediction

if TYPE_CHECKING:
    from egonav.geometry import PinholeCamera
    from egonav.prediction import PredictionConfig

__all__ = ["MapPosePredictor", "heading_offset", "map_pose_predictor"]

_GREY = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _edge_profile(rgb: np.ndarray) -> np.ndarray:
    """Zero-mean, unit-norm column profile of horizontal intensity change (every 4th row)."""
    grey = rgb[::4].astype(np.float32) @ _GREY
    profile = np.abs(np.diff(grey, axis=1)).sum(axis=0)
    profile -= profile.mean()
    return profile / (np.linalg.norm(profile) + 1e-9)


def heading_offset(current: np.ndarray, reference: np.ndarray, fx: float, max_shift_fraction: float = 0.25) -> float:
    """Yaw of the current view relative to the reference view (rad, CCW positive) from the column shift
    that best aligns their vertical-edge profiles (mean product over the overlap); 0 when the images
    differ in size."""
    if current.shape != reference.shape:
        return 0.0
    a, b = _edge_profile(current), _edge_profile(reference)
    width = len(a)
    # full[k] = Σ a[i + shift] b[i] with shift = k − (width − 1): the reference's column u appears at u + shift
    full = np.correlate(a, b, mode="full")
    shifts = np.arange(-(width - 1), width)
    limit = int(width * max_shift_fraction)
    keep = np.abs(shifts) <= limit
    score = full[keep] / (width - np.abs(shifts[keep]))
    return float(np.arctan2(shifts[keep][int(np.argmax(score))], fx))


class MapPosePredictor:
    """ŵ = (robot pose)⁻¹ ∘ (subgoal node pose), the robot pose being the matched node's position with
    the compass-corrected heading (only the matched pose's heading without a matched image)."""

    name = "map-poses"

    def __init__(self, fx: float | None = None) -> None:
        self.fx = fx
        self._current: np.ndarray | None = None

    def reset(self) -> None:
        self._current = None

    def push(self, rgb: np.ndarray, time_s: float) -> None:
        self._current = rgb

    def predict(self, query: SubgoalQuery) -> WaypointPrediction:
        robot = query.matched_pose
        if self.fx is not None and self._current is not None and query.matched_image is not None:
            offset = heading_offset(self._current, query.matched_image, self.fx)
            robot = Pose2D(robot.x, robot.y, robot.yaw + offset)
        rel = robot.inverse() @ query.subgoal_pose
        waypoint = np.array([rel.x, rel.y, rel.yaw])
        return WaypointPrediction(waypoint, waypoint[None, :], None)


def map_pose_predictor(config: PredictionConfig, camera: PinholeCamera) -> MapPosePredictor:
    """Registry factory of ``map-poses``: the compass works in pixels of ``camera``."""
    return MapPosePredictor(camera.fx)
