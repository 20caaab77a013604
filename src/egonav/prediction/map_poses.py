"""The weight-free default predictor: the subgoal node's stored pose in the matched node's frame.

Known failure modes: it assumes the robot stands exactly at the matched node with its heading, so it
ignores the robot's lateral and heading offset from the route; it sees no obstacles (it relies on the
refinement and the planner for those); its waypoint is only as good as localization.
"""

from __future__ import annotations

import numpy as np

from egonav.prediction.base import SubgoalQuery, WaypointPrediction

__all__ = ["MapPosePredictor"]


class MapPosePredictor:
    """ŵ = (matched node pose)⁻¹ ∘ (subgoal node pose), i.e. the recorded route one subgoal ahead."""

    name = "map-poses"

    def reset(self) -> None:
        """Nothing to forget: the predictor keeps no context."""

    def push(self, rgb: np.ndarray, time_s: float) -> None:
        """Frames are not used."""

    def predict(self, query: SubgoalQuery) -> WaypointPrediction:
        rel = query.matched_pose.inverse() @ query.subgoal_pose
        waypoint = np.array([rel.x, rel.y, rel.yaw])
        return WaypointPrediction(waypoint, waypoint[None, :], None)
