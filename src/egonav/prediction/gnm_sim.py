"""The GNM trained on egonav's own simulator, shipped with the package (``--predictor gnm-sim``).

The weights are float16 safetensors (``egonav/prediction/weights/gnm_sim.safetensors``) with the
training facts in the header metadata: the data's metric waypoint spacing (metres per output unit, which
replaces the official deployment's 0.05 for this model), epochs, frames and scenes. How the shipped file
was made is in docs/prediction.md; ``egonav export gnm-sim`` writes such a file from a training checkpoint.
"""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path

from egonav.files import atomic_path
from egonav.prediction import PredictionConfig

__all__ = ["SHIPPED_WEIGHTS", "load_any_gnm", "load_gnm_sim", "recorded_spacing", "save_half_safetensors",
           "write_gnm_sim"]

SHIPPED_WEIGHTS = Path(str(resources.files("egonav.prediction") / "weights" / "gnm_sim.safetensors"))


def write_gnm_sim(checkpoint: str | Path, out: str | Path, info: dict) -> Path:
    """Convert a training checkpoint (``egonav train gnm``) into float16 safetensors with ``info`` (and the
    checkpoint's waypoint spacing, epoch count and, for a fine-tune, the weights it started from) in the
    metadata; atomic."""
    import torch

    from egonav.checkpoints import CheckpointError

    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or "model" not in state or "metric_waypoint_spacing" not in state:
        raise CheckpointError(f"{checkpoint}: not a checkpoint written by `egonav train gnm`")
    meta = {"metric_waypoint_spacing": str(state["metric_waypoint_spacing"]), "epochs": str(int(state["epoch"]) + 1),
            "info": json.dumps(info, sort_keys=True), **({"fine_tuned_from": state["init"]} if "init" in state else {})}
    return save_half_safetensors(state["model"], out, meta)


def save_half_safetensors(tensors: dict, out: str | Path, meta: dict[str, str]) -> Path:
    """Write ``tensors`` (floating ones as float16) and ``meta`` as a safetensors file, atomically, readable by all."""
    from safetensors.torch import save_file

    half = {k: (v.half() if v.is_floating_point() else v).contiguous() for k, v in tensors.items()}
    out = Path(out)
    with atomic_path(out) as tmp:
        save_file(half, str(tmp), metadata=meta)
        os.chmod(tmp, 0o644)
    return out


def load_gnm_sim(path: str | Path | None = None, config: PredictionConfig | None = None):
    """(GNM in float32 eval mode, metadata dict) from the shipped weights or ``path``."""
    from egonav.checkpoints import CheckpointError, load_safetensors, strict_load
    from egonav.prediction.gnm import GNM

    path = Path(path) if path is not None else SHIPPED_WEIGHTS
    state, meta = load_safetensors(path, "the simulator-trained GNM weights are missing (reinstall egonav, or "
                                         "retrain them as docs/prediction.md describes)")
    config = config or PredictionConfig()
    if "metric_waypoint_spacing" not in meta:
        raise CheckpointError(f"{path}: no metric_waypoint_spacing in the metadata; not a gnm-sim weights file")
    model = GNM(config.context_size, 5, True, 1024, 1024)
    strict_load(model, {k: (v.float() if v.is_floating_point() else v) for k, v in state.items()},
                "GNM(context 5, 5 waypoints with angles)")
    return model.eval(), meta


def load_any_gnm(checkpoint: str | Path) -> tuple[object, float | None]:
    """(GNM in eval mode, its metres per waypoint unit or None) of any GNM file: ``'gnm-sim'`` (the shipped
    weights), a gnm-sim ``.safetensors`` file, an ``egonav train gnm`` checkpoint (which records its data's
    spacing) or an official ``.pth`` (None: the deployment's 0.05 m applies)."""
    from egonav.prediction.gnm import load_gnm

    if str(checkpoint) == "gnm-sim" or str(checkpoint).endswith(".safetensors"):
        model, meta = load_gnm_sim(None if str(checkpoint) == "gnm-sim" else checkpoint)
        return model, float(meta["metric_waypoint_spacing"])
    return load_gnm(checkpoint), recorded_spacing(checkpoint)


def recorded_spacing(checkpoint: str | Path) -> float | None:
    """The metric waypoint spacing (m per output unit) an egonav training checkpoint records; None for a file
    that records none (an official release, which pickles whole modules, or a plain state_dict)."""
    import torch

    from egonav.checkpoints import CheckpointError

    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    except Exception:  # an official release pickles whole modules: the loaders read it without them
        return None
    if not isinstance(state, dict) or "metric_waypoint_spacing" not in state:
        return None
    spacing = state["metric_waypoint_spacing"]
    if not isinstance(spacing, (int, float)) or not spacing > 0:
        raise CheckpointError(f"{checkpoint}: metric_waypoint_spacing {spacing!r} is not a positive number")
    return float(spacing)
