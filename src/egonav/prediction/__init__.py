"""Waypoint prediction toward the subgoal image (paper section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.geometry import PinholeCamera
from egonav.params import StageConfig, param
from egonav.prediction.base import WaypointPredictor
from egonav.registry import Registry
from egonav.runtime import runtime_param

__all__ = ["PREDICTORS", "PredictionConfig", "make_predictor", "predictor_overrides"]

PREDICTORS = Registry("waypoint predictor", "factory(config: PredictionConfig, camera: PinholeCamera) -> "
                      "WaypointPredictor")
"""Waypoint predictors by name (``prediction.predictor``)."""

PREDICTORS.register("map-poses", "egonav.prediction.map_poses:map_pose_predictor",
                    doc="weight-free: the subgoal node's pose in the matched node's frame, visual compass")
PREDICTORS.register("gnm-sim", "egonav.prediction.gnm_runtime:gnm_sim_predictor",
                    doc="the shipped simulator-trained GNM (checkpoint: another gnm-sim file, optional)")
PREDICTORS.register("gnm", "egonav.prediction.gnm_runtime:gnm_predictor", doc="GNM from an official or own .pth",
                    needs_checkpoint=True)
PREDICTORS.register("vint", "egonav.prediction.gnm_runtime:vint_predictor", doc="ViNT from an official or own "
                    ".pth (its waypoint head, as GNM's)", needs_checkpoint=True)
PREDICTORS.register("vint-sim", "egonav.prediction.gnm_runtime:vint_sim_predictor",
                    doc="the shipped simulator-trained ViNT (checkpoint: another vint-sim file, optional)")
PREDICTORS.register("vint-onnx", "egonav.prediction.gnm_runtime:vint_onnx_predictor", doc="ViNT exported to ONNX "
                    "(onnxruntime)", needs_checkpoint=True)
PREDICTORS.register("nomad", "egonav.prediction.gnm_runtime:nomad_predictor", doc="NoMaD from its state_dict "
                    "(DDPM sampling; context_size 3)", needs_checkpoint=True)
PREDICTORS.register("nomad-sim", "egonav.prediction.gnm_runtime:nomad_sim_predictor",
                    doc="the shipped simulator-trained NoMaD (context_size 3; checkpoint: another nomad-sim file, optional)")
PREDICTORS.register("nomad-onnx", "egonav.prediction.gnm_runtime:nomad_onnx_predictor", doc="NoMaD exported to a "
                    "folder of three ONNX files (onnxruntime; context_size 3)", needs_checkpoint=True)
PREDICTORS.register("gnm-onnx", "egonav.prediction.onnx_gnm:onnx_predictor", doc="GNM exported to ONNX "
                    "(onnxruntime)", needs_checkpoint=True)

NOMAD_PREDICTORS = ("nomad", "nomad-sim", "nomad-onnx")
RELEASED_CONTEXT = {**{name: 3 for name in NOMAD_PREDICTORS},
                    **{name: 5 for name in ("gnm", "gnm-sim", "gnm-onnx", "vint", "vint-sim", "vint-onnx")}}


@dataclass(frozen=True)
class PredictionConfig(StageConfig):
    """Which predictor proposes the waypoint ŵ, and how its output is read."""

    predictor: str = param(
        "map-poses", doc="waypoint predictor, a name of egonav.prediction.PREDICTORS (built in: 'map-poses', "
        "weight-free; 'gnm-sim', 'vint-sim', 'nomad-sim', shipped; 'gnm', 'vint', 'nomad', 'gnm-onnx', 'vint-onnx', "
        "'nomad-onnx', checkpoint)",
        source="DESIGN.md section 4", choices=PREDICTORS.names,
    )
    checkpoint: str = param("", doc="checkpoint file for learned predictors", source="user")
    runtime: str = runtime_param("the learned predictors (gnm, vint, nomad and their -sim weights)")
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
    goal_masked: bool = param(
        False, doc="NoMaD's exploration mode: the goal image is masked (and replaced by noise), so the waypoint "
        "follows the context alone; only the nomad predictors have it", source="NoMaD deployment explore.py")
    compass_range_rad: float = param(
        0.3, doc="the matched view corrects the heading (visual compass) while the in-place turn commanded since "
        "the last match is below this; beyond it the commanded turn alone sets the heading", unit="rad",
        source="our choice (the compass searches ±1/4 of the image width, ±22° at 90° HFOV)", lo=0.0, hi=3.2)


def make_predictor(config: PredictionConfig, camera: PinholeCamera) -> WaypointPredictor:
    """The predictor ``config`` selects, for a camera with intrinsics ``camera``."""
    PREDICTORS.require_checkpoint(config.predictor, config.checkpoint, "prediction.checkpoint")
    if config.goal_masked and config.predictor not in NOMAD_PREDICTORS:
        raise ValueError(f"prediction.goal_masked (exploration) needs a NoMaD predictor (nomad, nomad-sim, nomad-onnx), "
                         f"not {config.predictor!r}")
    return PREDICTORS.make(config.predictor, config, camera)


def predictor_overrides(spec: str) -> dict[str, object]:
    """Config overrides of a ``--predictor`` value: 'default' (none), 'NAME' or 'NAME:CHECKPOINT'; a learned
    predictor also sets its released context (NoMaD 3 frames, nomad.yaml; GNM and ViNT 5), so that a preset of
    one model can run another."""
    if spec == "default":
        return {}
    name, _, checkpoint = spec.partition(":")
    PREDICTORS.entry(name)
    context = {"prediction.context_size": RELEASED_CONTEXT[name]} if name in RELEASED_CONTEXT else {}
    return {"prediction.predictor": name, "prediction.checkpoint": checkpoint, **context}
