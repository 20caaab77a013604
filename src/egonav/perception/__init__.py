"""Traversability segmentation and the bird's-eye grid (paper section III-C)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.geometry import CameraMount, PinholeCamera
from egonav.params import ConfigError, StageConfig, param
from egonav.perception.base import Segmenter
from egonav.registry import Registry
from egonav.runtime import runtime_param

__all__ = ["SEGMENTERS", "PerceptionConfig", "make_segmenter", "traversable_class_ids"]

SEGMENTERS = Registry("segmenter", "factory(config: PerceptionConfig, camera: PinholeCamera, mount: CameraMount) -> "
                      "Segmenter")
"""Traversability segmenters by name (``perception.segmenter``)."""

SEGMENTERS.register("ground-plane", "egonav.perception.ground_plane:ground_plane_segmenter",
                    doc="weight-free default: RANSAC floor plane in the depth image")
SEGMENTERS.register("sim-labels", "egonav.perception.sim_labels:sim_label_segmenter",
                    doc="the simulator's semantic labels (a perfect segmenter, for ablations)")
SEGMENTERS.register("dformerv2", "egonav.perception.dformerv2_segmenter:dformerv2_segmenter",
                    doc="DFormerv2 (official .pth, or its ONNX export)", needs_checkpoint=True)
SEGMENTERS.register("onnx", "egonav.perception.onnx_segmenter:onnx_segmenter",
                    doc="a user's ONNX segmentation model (inputs rgb and/or depth)", needs_checkpoint=True)


@dataclass(frozen=True)
class PerceptionConfig(StageConfig):
    """Segmenter choice and the bird's-eye traversability grid."""

    segmenter: str = param(
        "ground-plane", doc="segmenter, a name of egonav.perception.SEGMENTERS (built in: 'ground-plane', "
        "weight-free; 'sim-labels', simulator ground truth; 'dformerv2' and 'onnx', checkpoint)",
        source="DESIGN.md section 4", choices=SEGMENTERS.names,
    )
    checkpoint: str = param("", doc="checkpoint or ONNX file for learned segmenters (dformerv2: official .pth "
                            "or an `egonav export dformerv2` .onnx)", source="user")
    traversable_classes: str = param("1,19", doc="comma-separated class ids (0-based output channels) that are "
                                     "traversable, for learned segmenters", source="reference sheet 2.3: floor, floor mat")
    runtime: str = runtime_param("dformerv2 from a .pth checkpoint")
    learned_input_height: int = param(240, doc="input height of a learned segmenter run from a checkpoint (ONNX "
                                      "files have their own)", unit="px", source="our choice (the "
                                      "camera's 320×240; the official NYU size is 480×640)", lo=32, hi=4096)
    learned_input_width: int = param(320, doc="input width of a learned segmenter run from a checkpoint",
                                     unit="px", source="our choice", lo=32, hi=4096)
    grid_resolution_m: float = param(0.05, doc="cell size of the bird's-eye grid", unit="m",
                                     source="our choice", lo=0.005, hi=1.0)
    max_range_m: float = param(4.0, doc="depth beyond this is not used for the grid", unit="m",
                               source="our choice (usable range of indoor RGB-D cameras)", lo=0.1, hi=50.0)
    floor_tolerance_m: float = param(0.04, doc="points within this height of the floor plane are floor", unit="m",
                                     source="reference sheet (max(3 cm, k z²)); our choice", lo=0.0, lo_open=True, hi=1.0)
    max_normal_tilt_deg: float = param(20.0, doc="floor pixels' local normal must be within this of the plane's",
                                       unit="deg", source="reference sheet (15-20°)", lo=1.0, hi=89.0)
    ransac_iterations: int = param(64, doc="plane hypotheses tried around the mounting prior", source="our choice",
                                   lo=1, hi=10000)
    obstacle_min_height_m: float = param(0.05, doc="points higher than this above the floor are obstacles", unit="m",
                                         source="our choice (above the floor tolerance)", lo=0.0, hi=2.0)
    obstacle_max_height_m: float = param(1.0, doc="points higher than this are overhead and ignored", unit="m",
                                         source="robot height + margin (LoCoBot 0.95 m)", lo=0.1, hi=5.0)
    seed: int = param(0, doc="seed of the RANSAC sampling", source="our choice", lo=0, hi=2**31 - 1)
    segmentation_stride: int = param(2, doc="the ground-plane segmenter works on every n-th row and column",
                                     source="reference sheet (stride 4-8); our choice for 320×240", lo=1, hi=16)
    grid_column_stride: int = param(2, doc="every n-th image column is projected into the grid (rows all)",
                                    source="our choice (columns are 2 cm apart at 3 m, rows up to 12 cm)", lo=1, hi=16)


def traversable_class_ids(config: PerceptionConfig) -> list[int]:
    """``perception.traversable_classes`` as integers."""
    try:
        return [int(c) for c in config.traversable_classes.split(",") if c.strip()]
    except ValueError:
        raise ConfigError("perception.traversable_classes", "expected comma-separated integers, got "
                          f"{config.traversable_classes!r}") from None


def make_segmenter(config: PerceptionConfig, camera: PinholeCamera, mount: CameraMount) -> Segmenter:
    """The segmenter ``config`` selects, for a camera with intrinsics ``camera`` mounted at ``mount``."""
    SEGMENTERS.require_checkpoint(config.segmenter, config.checkpoint, "perception.checkpoint")
    return SEGMENTERS.make(config.segmenter, config, camera, mount)
