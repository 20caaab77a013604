"""Waypoint prediction toward the subgoal image (paper section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["PredictionConfig"]


@dataclass(frozen=True)
class PredictionConfig(StageConfig):
    """Which predictor proposes the waypoint ŵ, and how its output is read."""

    predictor: str = param(
        "map-poses", doc="'map-poses' (weight-free: subgoal pose in the matched node's frame), 'gnm-sim' (the "
        "shipped simulator-trained GNM; needs torch) or 'gnm' (checkpoint)",
        source="DESIGN.md section 4", choices=("map-poses", "gnm-sim", "gnm"),
    )
    checkpoint: str = param("", doc="checkpoint file for learned predictors", source="user")
    context_size: int = param(5, doc="past frames given to the model besides the current one",
                              source="GNM gnm.yaml context_size", lo=0, hi=32)
    context_spacing_s: float = param(0.25, doc="time between context frames (the model's training rate, 4 Hz)",
                                     unit="s", source="GNM training data (4 Hz)", lo=0.0, lo_open=True, hi=10.0)
    waypoint_index: int = param(2, doc="which of the predicted waypoints is used (0-based)",
                                source="GNM deployment (third waypoint)", lo=0, hi=7)
    metres_per_unit: float = param(
        0.05, doc="metres per normalised waypoint unit", unit="m",
        source="GNM deployment: max_v / frame_rate = 0.2 / 4", lo=0.0, lo_open=True, hi=10.0,
    )
