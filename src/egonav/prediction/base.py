"""The waypoint predictor protocol: context frames in, an ego-centric waypoint toward a subgoal out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from egonav.geometry import Pose2D

__all__ = ["SubgoalQuery", "WaypointPrediction", "WaypointPredictor"]


@dataclass(frozen=True, eq=False)
class SubgoalQuery:
    """What the predictor is asked: the subgoal image, the stored map poses of the matched and the
    subgoal node (world frame; learned predictors use only the image), and the matched view's image."""

    image: np.ndarray
    matched_pose: Pose2D
    subgoal_pose: Pose2D
    matched_image: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class WaypointPrediction:
    """ŵ = (x, y, Δθ) in the base frame (m, m, rad); all predicted waypoints (K, 3); the model's
    temporal-distance estimate to the subgoal (None when the predictor has none)."""

    waypoint: np.ndarray
    waypoints: np.ndarray
    distance: float | None = None


@runtime_checkable
class WaypointPredictor(Protocol):
    """Predicts a waypoint toward a subgoal from the recent camera frames."""

    name: str

    def reset(self) -> None:
        """Forget the context (a new episode)."""
        ...

    def push(self, rgb: np.ndarray, time_s: float) -> None:
        """Give the current camera frame."""
        ...

    def predict(self, query: SubgoalQuery) -> WaypointPrediction:
        """The waypoint toward ``query``'s subgoal from the frames pushed so far."""
        ...
