"""NoMaD as three ONNX files (``vision_encoder.onnx``, ``noise_pred.onnx``, ``dist_pred.onnx``, the split of the
official deployment) and its sampler on onnxruntime (the DDPM steps in NumPy).

Inputs and outputs (dynamic batch): the vision encoder takes ``obs`` (B, 3·(context + 1), 96, 96), ``goal``
(B, 3, 96, 96) and ``goal_mask`` (B,) int64 (0 = goal used, 1 = masked) and gives ``cond`` (B, D); the noise
network takes ``sample`` (B, 8, 2), ``timestep`` (B,) int64 and ``cond`` and gives ``noise`` (B, 8, 2); the
distance head takes ``cond`` and gives ``distance`` (B, 1). The DDPM steps between the noise network's calls
are :func:`egonav.prediction.nomad.sample_actions` (NumPy).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from egonav.onnx_io import export_onnx, ort_session
from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, TRAJECTORY_LENGTH, NoMaD, NoMaDParts, shared_context, torch_parts

__all__ = ["PARTS", "check_nomad_export", "export_nomad_onnx", "onnx_parts"]

PARTS = ("vision_encoder", "noise_pred", "dist_pred")


def _part_example(model: NoMaD, part: str) -> tuple:
    """(module, example inputs, input names, output names) of one part."""
    import torch

    width, height = NOMAD_IMAGE_SIZE
    encoder = model.vision_encoder
    dim = encoder.obs_encoding_size
    if part == "vision_encoder":
        inputs = (torch.zeros(1, 3 * (encoder.context_size + 1), height, width), torch.zeros(1, 3, height, width),
                  torch.zeros(1, dtype=torch.long))
        return encoder, inputs, ["obs", "goal", "goal_mask"], ["cond"]
    if part == "noise_pred":
        inputs = (torch.zeros(1, TRAJECTORY_LENGTH, 2), torch.zeros(1, dtype=torch.long), torch.zeros(1, dim))
        return model.noise_pred_net, inputs, ["sample", "timestep", "cond"], ["noise"]
    return model.dist_pred_net, (torch.zeros(1, dim),), ["cond"], ["distance"]


def _export_part(model: NoMaD, part: str, path: Path) -> Path:
    module, inputs, names, outputs = _part_example(model, part)
    return export_onnx(module, inputs, path, names, outputs, dynamic_axes={n: {0: "batch"} for n in names + outputs})


def export_nomad_onnx(model: NoMaD, directory: str | Path) -> dict[str, Path]:
    """Write the three parts of ``model`` (eval mode) into ``directory`` (created), each atomically."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return {part: _export_part(model, part, directory / f"{part}.onnx") for part in PARTS}


def onnx_parts(paths: dict[str, Path] | str | Path, threads: int | None = None) -> NoMaDParts:
    """The three parts on onnxruntime, from a directory holding ``{part}.onnx`` or a dict part → file."""
    if not isinstance(paths, dict):
        directory = Path(paths)
        if not directory.is_dir():
            raise ValueError(f"{directory}: not a directory of NoMaD ONNX files ({', '.join(p + '.onnx' for p in PARTS)})")
        paths = {part: directory / f"{part}.onnx" for part in PARTS}
    sessions = {part: ort_session(paths[part], threads) for part in PARTS}

    def run(part: str, output: str, names: tuple[str, ...]) -> Callable[..., np.ndarray]:
        session = sessions[part]
        return lambda *arrays: session.run([output], dict(zip(names, arrays)))[0]

    obs_channels = sessions["vision_encoder"].get_inputs()[0].shape[1]
    return NoMaDParts(shared_context(run("vision_encoder", "cond", ("obs", "goal", "goal_mask"))),
                      run("noise_pred", "noise", ("sample", "timestep", "cond")),
                      run("dist_pred", "distance", ("cond",)), obs_channels // 3 - 1)


def check_nomad_export(model: NoMaD, paths: dict[str, Path] | str | Path, seed: int = 0) -> float:
    """Largest |onnxruntime − torch| over the three parts on random inputs (batch 2, one goal masked)."""
    width, height = NOMAD_IMAGE_SIZE
    rng = np.random.default_rng(seed)
    context = model.vision_encoder.context_size
    obs = rng.standard_normal((2, 3 * (context + 1), height, width)).astype(np.float32)
    goal = rng.standard_normal((2, 3, height, width)).astype(np.float32)
    mask = np.array([0, 1], dtype=np.int64)
    sample = rng.standard_normal((2, TRAJECTORY_LENGTH, 2)).astype(np.float32)
    steps = np.array([9, 0], dtype=np.int64)
    reference, exported = torch_parts(model), onnx_parts(paths)
    cond = reference.encode(obs, goal, mask)
    gaps = [np.abs(cond - exported.encode(obs, goal, mask)).max(),
            np.abs(reference.predict_noise(sample, steps, cond) - exported.predict_noise(sample, steps, cond)).max(),
            np.abs(reference.distance(cond) - exported.distance(cond)).max()]
    return float(max(gaps))
