"""GNM as ONNX: export from the torch model and run with onnxruntime (CPU by default)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.onnx_io import export_onnx, ort_session
from egonav.prediction import PredictionConfig
from egonav.prediction.gnm import GNM, IMAGE_SIZE, GnmPredictor, Runner

__all__ = ["export_gnm_onnx", "onnx_predictor", "onnx_runner"]


def export_gnm_onnx(model: GNM, path: str | Path, opset: int = 17) -> Path:
    """Write ``model`` (eval mode) as ONNX with inputs obs, goal and outputs distance, actions (dynamic batch)."""
    import torch

    width, height = IMAGE_SIZE
    obs = torch.zeros(1, 3 * (model.context_size + 1), height, width)
    goal = torch.zeros(1, 3, height, width)
    batch = {0: "batch"}
    return export_onnx(model, (obs, goal), path, ["obs", "goal"], ["distance", "actions"], opset=opset,
                       dynamic_axes={"obs": batch, "goal": batch, "distance": batch, "actions": batch})


def onnx_runner(path: str | Path, threads: int = 2, providers: list[str] | None = None) -> Runner:
    """A GNM runner on onnxruntime (``providers`` default to the CPU)."""
    session = ort_session(path, threads, providers)

    def run(obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, actions = session.run(["distance", "actions"], {"obs": obs, "goal": goal})
        return dist, actions

    return run


def onnx_predictor(path: str | Path, config: PredictionConfig | None = None) -> GnmPredictor:
    return GnmPredictor(onnx_runner(path), config, name=f"gnm-onnx:{Path(path).name}")
