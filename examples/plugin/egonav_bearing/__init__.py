"""An egonav plugin: the ``bearing`` waypoint predictor, registered through the ``egonav.backends`` entry point.

It proposes the point at most ``REACH_M`` toward the subgoal node, seen from the matched node's stored pose:
the map-pose predictor without its visual compass. It shows the whole contract of a predictor: a factory
with the registry's signature, and a class with ``name``, ``reset``, ``push`` and ``predict``.
"""

from __future__ import annotations

import numpy as np

from egonav.prediction import PREDICTORS
from egonav.prediction.base import SubgoalQuery, WaypointPrediction

REACH_M = 1.0


class BearingPredictor:
    """ŵ = the subgoal's position in the matched node's frame, shortened to at most REACH_M (m)."""

    name = "bearing"

    def reset(self) -> None:
        """No context to forget."""

    def push(self, rgb: np.ndarray, time_s: float) -> None:
        """Frames are not used."""

    def predict(self, query: SubgoalQuery) -> WaypointPrediction:
        relative = query.matched_pose.inverse() @ query.subgoal_pose
        xy = np.array([relative.x, relative.y])
        distance = float(np.hypot(*xy))
        if distance > REACH_M:
            xy *= REACH_M / distance
        waypoint = np.array([xy[0], xy[1], np.arctan2(xy[1], xy[0]) if distance > 1e-9 else 0.0])
        return WaypointPrediction(waypoint, waypoint[None, :])


def bearing_predictor(config, camera) -> BearingPredictor:
    """The registry's factory: (PredictionConfig, PinholeCamera) → predictor."""
    return BearingPredictor()


def register() -> None:
    """The entry point egonav runs in every process (benchmark workers too) before its registries are read."""
    PREDICTORS.register("bearing", bearing_predictor, doc="example plugin: head for the subgoal node, ≤ 1 m",
                        replace=True)
