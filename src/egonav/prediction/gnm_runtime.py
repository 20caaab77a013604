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

__all__ = ["gnm_predictor", "gnm_sim_predictor", "nomad_onnx_predictor", "nomad_predictor", "nomad_sim_predictor",
           "vint_onnx_predictor", "vint_predictor", "vint_sim_predictor"]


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


def _vint_on_runtime(config: PredictionConfig, weights: Path, kind: str, name: str, load) -> GnmPredictor:
    """A ViNT predictor (85×64 frames without a crop) on ``config.runtime``, split at its observation encoder
    (:mod:`egonav.prediction.factored`; onnxruntime: two exports of ``weights`` cached as ``kind``)."""
    from egonav.prediction.factored import factored_vint_runner

    runtime = choose_runtime(config.runtime, kind)
    return GnmPredictor(factored_vint_runner(load(), runtime, weights, kind), config, name=name, crop=False)


def vint_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``vint``: a ViNT checkpoint (``config.checkpoint``: the official ``.pth`` or a
    state_dict) on ``config.runtime``: 85×64 frames resized without a crop (the deployment's
    ``transform_images``) at the 4 Hz spacing, oldest first; the third waypoint × ``metres_per_unit``; its
    context size must be the configuration's. ``camera`` is unused."""
    from egonav.prediction.vint import load_vint

    def load():
        model = load_vint(config.checkpoint)
        _require_context(config, "ViNT", model.context_size)
        return model

    return _vint_on_runtime(config, Path(config.checkpoint), "vint", f"vint:{Path(config.checkpoint).name}", load)


def _sim_network(config: PredictionConfig, kind: str):
    """(weights file, metres per unit, loader) of the shipped ``kind``-sim network or ``config.checkpoint``."""
    from egonav.prediction.sim_networks import SHIPPED, load_sim_network

    weights = Path(config.checkpoint) if config.checkpoint else SHIPPED[kind]
    model, meta = load_sim_network(kind, weights)
    return weights, float(meta["metric_waypoint_spacing"]), lambda: model


def vint_sim_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``vint-sim``: the shipped simulator-trained ViNT (or the vint-sim file
    ``config.checkpoint``) as ``vint``, metres per unit = its training data's waypoint spacing."""
    weights, spacing, load = _sim_network(config, "vint")
    _require_context(config, "ViNT", load().context_size)
    config = dataclasses.replace(config, metres_per_unit=spacing)
    return _vint_on_runtime(config, weights, "vint-sim", "vint-sim", load)


def vint_onnx_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``vint-onnx``: a ViNT exported by ``egonav export vint`` (``config.checkpoint``) on
    onnxruntime, frames without a crop."""
    return onnx_predictor(config, name=f"vint-onnx:{Path(config.checkpoint).name}", crop=False)


def _nomad(config: PredictionConfig, parts, name: str) -> GnmPredictor:
    """A NoMaD predictor: 96×96 frames without a crop at the 4 Hz spacing, 8 DDPM samples from a generator
    seeded at every reset, the first taken, its third waypoint × ``metres_per_unit``; exploration mode (the
    goal masked) when ``config.goal_masked``."""
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, NoMaDRunner

    _require_context(config, "NoMaD", parts.context_size)
    return GnmPredictor(NoMaDRunner(parts, explore=config.goal_masked), config, name=name,
                        image_size=NOMAD_IMAGE_SIZE, crop=False)


def _nomad_on_runtime(config: PredictionConfig, weights: Path, kind: str, name: str, model) -> GnmPredictor:
    from egonav.prediction.factored import factored_nomad_parts

    return _nomad(config, factored_nomad_parts(model, choose_runtime(config.runtime, kind), weights, kind), name)


def nomad_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``nomad``: a NoMaD state_dict (``config.checkpoint``) on ``config.runtime`` (split at
    its observation encoder: four cached ONNX parts on onnxruntime, or torch). Its context size (3) must be the configuration's.
    ``camera`` is unused."""
    from egonav.prediction.nomad import load_nomad

    return _nomad_on_runtime(config, Path(config.checkpoint), "nomad", f"nomad:{Path(config.checkpoint).name}",
                             load_nomad(config.checkpoint))


def nomad_sim_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``nomad-sim``: the shipped simulator-trained NoMaD (or the nomad-sim file
    ``config.checkpoint``) as ``nomad``, metres per unit = its training data's waypoint spacing."""
    weights, spacing, load = _sim_network(config, "nomad")
    return _nomad_on_runtime(dataclasses.replace(config, metres_per_unit=spacing), weights, "nomad-sim", "nomad-sim",
                             load())


def nomad_onnx_predictor(config: PredictionConfig, camera=None) -> GnmPredictor:
    """Registry factory of ``nomad-onnx``: a folder written by ``egonav export nomad`` (``config.checkpoint``) on
    onnxruntime (the NumPy sampler); the context size is read from the encoder's input."""
    from egonav.prediction.onnx_nomad import onnx_parts

    return _nomad(config, onnx_parts(config.checkpoint), f"nomad-onnx:{Path(config.checkpoint).name}")
