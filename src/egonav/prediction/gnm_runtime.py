"""The GNM-like predictors (``gnm``, ``gnm-sim``, ``vint``, ``nomad``) on the runtime ``prediction.runtime`` picks.

onnxruntime runs an export of the weights made once and cached by their hash (:mod:`egonav.runtime`);
torch runs the model itself. Both give the same waypoints within 1e-4 normalised units.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from egonav.prediction import PredictionConfig
from egonav.prediction.gnm import GnmPredictor, load_gnm, torch_runner
from egonav.prediction.gnm_sim import SHIPPED_WEIGHTS, load_gnm_sim
from egonav.prediction.onnx_gnm import cached_gnm_export, onnx_predictor
from egonav.runtime import choose_runtime

__all__ = ["gnm_predictor", "gnm_sim_predictor", "nomad_predictor", "vint_predictor"]


def gnm_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``gnm``: the checkpoint ``config.checkpoint`` (an official ``.pth`` or a state_dict)
    on ``config.runtime`` (torch: on the CPU). ``camera`` is unused (the registry's signature)."""
    if choose_runtime(config.runtime, "gnm") == "onnxruntime":
        path = cached_gnm_export(config.checkpoint, f"gnm-context{config.context_size}",
                                 lambda: (load_gnm(config.checkpoint, config), None))
        return onnx_predictor(config, name=f"gnm:{Path(config.checkpoint).name}", path=path)
    return GnmPredictor.from_checkpoint(config.checkpoint, config)


def gnm_sim_predictor(config: PredictionConfig | None = None, camera=None) -> GnmPredictor:
    """Registry factory of ``gnm-sim``: the simulator-trained weights (``config.checkpoint``, or the shipped ones
    when it is empty) on ``config.runtime``, metres per unit = the training data's waypoint spacing.
    ``camera`` is unused (the registry's signature)."""
    config = config or PredictionConfig()
    weights = Path(config.checkpoint) if config.checkpoint else SHIPPED_WEIGHTS
    if choose_runtime(config.runtime, "gnm-sim") == "onnxruntime":

        def load():
            model, meta = load_gnm_sim(weights, config)
            return model, float(meta["metric_waypoint_spacing"])

        return onnx_predictor(config, name="gnm-sim", path=cached_gnm_export(weights, "gnm-sim", load))
    model, meta = load_gnm_sim(weights, config)
    config = dataclasses.replace(config, metres_per_unit=float(meta["metric_waypoint_spacing"]))
    return GnmPredictor(torch_runner(model), config, name="gnm-sim")


def _require_context(config: PredictionConfig, model: str, context_size: int) -> None:
    """A checkpoint's context size must be the configuration's (the frames the predictor stacks)."""
    from egonav.checkpoints import CheckpointError

    if context_size != config.context_size:
        raise CheckpointError(f"{config.checkpoint}: the {model} has context size {context_size}, the "
                              f"configuration {config.context_size} (prediction.context_size)")


def vint_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``vint``: a ViNT checkpoint (``config.checkpoint``: the official ``.pth`` or a
    state_dict) on ``config.runtime``: 85×64 frames resized without a crop (the deployment's
    ``transform_images``) at the 4 Hz spacing, oldest first; the third waypoint × ``metres_per_unit``; its
    context size must be the configuration's. ``camera`` is unused."""
    from egonav.prediction.vint import load_vint

    name = f"vint:{Path(config.checkpoint).name}"

    def load():
        model = load_vint(config.checkpoint)
        _require_context(config, "ViNT", model.context_size)
        return model

    if choose_runtime(config.runtime, "vint") == "onnxruntime":
        return onnx_predictor(config, name=name, path=cached_gnm_export(config.checkpoint, "vint",
                                                                         lambda: (load(), None)), crop=False)
    return GnmPredictor(torch_runner(load()), config, name=name, crop=False)


def nomad_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``nomad``: a NoMaD state_dict (``config.checkpoint``) in navigation mode on torch
    (its ONNX export is not built): 96×96 frames without a crop at the 4 Hz spacing, 8 DDPM samples from a
    generator seeded at every reset, the first taken; its third waypoint × ``metres_per_unit``. Its context
    size (3) must be the configuration's. ``camera`` is unused."""
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, NoMaDRunner, load_nomad

    if config.runtime == "onnxruntime":
        raise ValueError("the nomad predictor runs on torch only (prediction.runtime: torch or auto)")
    choose_runtime("torch", "nomad")  # names what to install when torch is missing
    model = load_nomad(config.checkpoint)
    _require_context(config, "NoMaD", model.vision_encoder.context_size)
    return GnmPredictor(NoMaDRunner(model), config, name=f"nomad:{Path(config.checkpoint).name}",
                        image_size=NOMAD_IMAGE_SIZE, crop=False)
