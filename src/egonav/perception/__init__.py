"""Traversability segmentation and the bird's-eye grid (paper section III-C)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["PerceptionConfig"]


@dataclass(frozen=True)
class PerceptionConfig(StageConfig):
    """Segmenter choice and the bird's-eye traversability grid."""

    segmenter: str = param(
        "ground-plane", doc="'ground-plane' (weight-free, depth only), 'sim-labels' (simulator ground truth), "
        "'dformerv2' (checkpoint) or 'onnx' (a user's model)",
        source="DESIGN.md section 4", choices=("ground-plane", "sim-labels", "dformerv2", "onnx"),
    )
    checkpoint: str = param("", doc="checkpoint or ONNX file for learned segmenters", source="user")
    grid_resolution_m: float = param(0.05, doc="cell size of the bird's-eye grid", unit="m",
                                     source="our choice", lo=0.005, hi=1.0)
    max_range_m: float = param(4.0, doc="depth beyond this is not used for the grid", unit="m",
                               source="our choice (usable range of indoor RGB-D cameras)", lo=0.1, hi=50.0)
    floor_tolerance_m: float = param(0.05, doc="points within this height of the floor plane are floor", unit="m",
                                     source="our choice", lo=0.0, lo_open=True, hi=1.0)
