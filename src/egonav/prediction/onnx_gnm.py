"""GNM as ONNX: export from the torch model and run with onnxruntime (CPU by default)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from egonav.prediction import PredictionConfig
from egonav.prediction.gnm import GNM, IMAGE_SIZE, GnmPredictor, Runner

__all__ = ["export_gnm_onnx", "onnx_predictor", "onnx_runner"]


def export_gnm_onnx(model: GNM, path: str | Path, opset: int = 17) -> Path:
    """Write ``model`` (eval mode) as ONNX with inputs obs, goal and outputs distance, actions (dynamic batch)."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    width, height = IMAGE_SIZE
    obs = torch.zeros(1, 3 * (model.context_size + 1), height, width)
    goal = torch.zeros(1, 3, height, width)
    tmp = path.with_name(f".{path.name}.tmp")
    # The TorchScript exporter needs only the onnx package (the torch.export one also needs onnxscript).
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.onnx")
        warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export.*")
        _export(torch, model, obs, goal, tmp, opset)
    tmp.replace(path)
    return path


def _export(torch, model: GNM, obs, goal, tmp: Path, opset: int) -> None:
    torch.onnx.export(model.eval(), (obs, goal), str(tmp), input_names=["obs", "goal"],
                      output_names=["distance", "actions"], opset_version=opset, dynamo=False,
                      dynamic_axes={"obs": {0: "batch"}, "goal": {0: "batch"}, "distance": {0: "batch"},
                                    "actions": {0: "batch"}})


def onnx_runner(path: str | Path, threads: int = 2, providers: list[str] | None = None) -> Runner:
    """A GNM runner on onnxruntime (``providers`` default to the CPU)."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=providers or ["CPUExecutionProvider"])

    def run(obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, actions = session.run(["distance", "actions"], {"obs": obs, "goal": goal})
        return dist, actions

    return run


def onnx_predictor(path: str | Path, config: PredictionConfig | None = None) -> GnmPredictor:
    return GnmPredictor(onnx_runner(path), config, name=f"gnm-onnx:{Path(path).name}")
