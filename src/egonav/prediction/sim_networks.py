"""ViNT and NoMaD trained on egonav's own simulator, shipped with the package (``vint-sim``, ``nomad-sim``).

The files are float16 safetensors (``egonav/prediction/weights/{vint,nomad}_sim.safetensors``) in the official
classes' key layout, with the training facts in the header metadata: the model kind, its constructor
arguments (smaller than the released ones: docs/prediction.md), the data's metric waypoint spacing (metres
per output unit), epochs and the dataset. Two parts of the official layout that never take part in a forward
pass are not stored, which keeps each file under 25 MB: EfficientNet's ImageNet classifier (``_fc``, 1280 →
1000, in both encoders) and the transformer's template layer (``sa_layer``, from which the encoder's layers
are copied). Loading fills them from the constructor, and every other key is loaded strictly.
``egonav export vint-sim`` / ``nomad-sim`` writes such a file from an ``egonav train vint|nomad`` checkpoint.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

__all__ = ["SHIPPED", "build_network", "is_unused_key", "load_any_network", "load_sim_network", "write_sim_network"]

SHIPPED = {kind: Path(str(resources.files("egonav.prediction") / "weights" / f"{kind}_sim.safetensors"))
           for kind in ("vint", "nomad")}


def is_unused_key(key: str) -> bool:
    """Whether a ViNT / NoMaD state_dict key belongs to a part no forward pass uses (``_fc``, ``sa_layer``)."""
    parts = key.split(".")
    return "_fc" in parts or "sa_layer" in parts


def build_network(kind: str, architecture: dict):
    """A fresh ViNT or NoMaD with the constructor arguments ``architecture`` (empty: the released configuration)."""
    if kind == "vint":
        from egonav.prediction.vint import ViNT

        return ViNT(**architecture)
    if kind == "nomad":
        from egonav.prediction.nomad import NoMaD

        return NoMaD(**architecture)
    raise ValueError(f"unknown network kind {kind!r}: vint or nomad")


def write_sim_network(checkpoint: str | Path, out: str | Path, info: dict, kind: str) -> Path:
    """Convert an ``egonav train {kind}`` checkpoint (``kind``: vint or nomad) into float16 safetensors without the unused parts,
    with ``info`` (the dataset's facts) and the checkpoint's kind, architecture, spacing and epochs in the
    metadata; atomic."""
    import torch

    from egonav.checkpoints import CheckpointError
    from egonav.prediction.gnm_sim import save_half_safetensors

    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("kind") != kind or "model" not in state:
        raise CheckpointError(f"{checkpoint}: not a checkpoint written by `egonav train {kind}`")
    tensors = {k: v for k, v in state["model"].items() if not is_unused_key(k)}
    meta = {"kind": state["kind"], "architecture": json.dumps(state["architecture"], sort_keys=True),
            "metric_waypoint_spacing": str(state["metric_waypoint_spacing"]), "epochs": str(int(state["epoch"]) + 1),
            "info": json.dumps(info, sort_keys=True)}
    return save_half_safetensors(tensors, out, meta)


def load_sim_network(kind: str, path: str | Path | None = None):
    """(ViNT or NoMaD in float32 eval mode, metadata dict) from the shipped ``kind`` weights or ``path``."""
    from egonav.checkpoints import CheckpointError, load_safetensors, strict_load

    path = Path(path) if path else SHIPPED[kind]
    state, meta = load_safetensors(path, f"the simulator-trained {kind} weights are missing (reinstall egonav, "
                                         "or retrain them as docs/prediction.md describes)")
    if meta.get("kind") != kind or "metric_waypoint_spacing" not in meta or "architecture" not in meta:
        raise CheckpointError(f"{path}: not {kind}-sim weights (metadata kind {meta.get('kind')!r}; a file of "
                              f"`egonav export {kind}-sim` records kind, architecture and metric_waypoint_spacing)")
    architecture = json.loads(meta["architecture"])
    model = build_network(kind, architecture)
    constructed = {k: v for k, v in model.state_dict().items() if is_unused_key(k)}
    strict_load(model, {**constructed, **{k: (v.float() if v.is_floating_point() else v) for k, v in state.items()}},
                f"{kind} {architecture}")
    return model.eval(), meta


def load_any_network(kind: str, source: str | Path):
    """(ViNT or NoMaD in eval mode, its metres per waypoint unit or None) of any file of ``kind``: ``'vint-sim'`` /
    ``'nomad-sim'`` (the shipped weights), a -sim ``.safetensors`` file, an ``egonav train`` checkpoint (which
    records its data's spacing) or an official release (None: the deployment's 0.05 m applies)."""
    from egonav.prediction.gnm_sim import recorded_spacing

    if str(source) == f"{kind}-sim" or str(source).endswith(".safetensors"):
        model, meta = load_sim_network(kind, None if str(source) == f"{kind}-sim" else source)
        return model, float(meta["metric_waypoint_spacing"])
    if kind == "vint":
        from egonav.prediction.vint import load_vint as load
    else:
        from egonav.prediction.nomad import load_nomad as load
    return load(source), recorded_spacing(source)
