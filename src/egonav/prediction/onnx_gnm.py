"""GNM (and ViNT, which takes the same inputs) as ONNX: export from the torch model and run with onnxruntime
(CPU by default).

An export may record the model's metres per output unit in its metadata (``metres_per_unit``; the
gnm-sim weights carry their training data's waypoint spacing); the predictor then uses it instead of
``prediction.metres_per_unit``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from egonav.onnx_io import export_onnx, ort_session
from egonav.prediction import PredictionConfig
from egonav.prediction.gnm import GNM, IMAGE_SIZE, GnmPredictor, Runner

__all__ = ["cached_gnm_export", "check_gnm_export", "export_gnm_onnx", "onnx_predictor", "onnx_runner"]


METRES_PER_UNIT_KEY = "metres_per_unit"


def export_gnm_onnx(model: GNM, path: str | Path, opset: int = 17, metres_per_unit: float | None = None) -> Path:
    """Write ``model`` (eval mode) as ONNX with inputs obs, goal and outputs distance, actions (dynamic
    batch); ``metres_per_unit`` (m per output unit), when given, goes into the metadata."""
    import torch

    width, height = IMAGE_SIZE
    obs = torch.zeros(1, 3 * (model.context_size + 1), height, width)
    goal = torch.zeros(1, 3, height, width)
    batch = {0: "batch"}
    return export_onnx(model, (obs, goal), path, ["obs", "goal"], ["distance", "actions"], opset=opset,
                       dynamic_axes={"obs": batch, "goal": batch, "distance": batch, "actions": batch},
                       metadata=None if metres_per_unit is None else {METRES_PER_UNIT_KEY: repr(float(metres_per_unit))})


def onnx_runner(path: str | Path, threads: int | None = None, providers: list[str] | None = None) -> Runner:
    """A GNM runner on onnxruntime (threads: the process's choice when None; ``providers`` default to the CPU)."""
    return _runner(ort_session(path, threads, providers))


def _runner(session) -> Runner:

    def run(obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, actions = session.run(["distance", "actions"], {"obs": obs, "goal": goal})
        return dist, actions

    return run


def onnx_predictor(config: PredictionConfig, camera=None, threads: int | None = None, name: str | None = None,
                   path: str | Path | None = None, crop: bool = True) -> GnmPredictor:
    """A GnmPredictor on the ONNX file ``path`` (default ``config.checkpoint``); its recorded metres per unit,
    if any, win over the configuration's (``camera`` is unused: the registry's signature); ``crop``: GNM's 4:3
    centre crop of the frames."""
    path = path or config.checkpoint
    session = ort_session(path, threads)
    recorded = session.get_modelmeta().custom_metadata_map.get(METRES_PER_UNIT_KEY)
    if recorded is not None:
        config = dataclasses.replace(config, metres_per_unit=float(recorded))
    return GnmPredictor(_runner(session), config, name=name or f"gnm-onnx:{Path(path).name}", crop=crop)


def cached_gnm_export(weights: str | Path, kind: str, load: Callable[[], tuple[GNM, float | None]]) -> Path:
    """The cached ONNX export of the GNM weights file ``weights`` (``load()`` gives the torch model and its
    metres per unit, called only when the cache lacks the export)."""
    from egonav.runtime import cached_export

    def export(path: Path) -> None:
        model, metres_per_unit = load()
        export_gnm_onnx(model, path, metres_per_unit=metres_per_unit)

    return cached_export(weights, kind, export)


def check_gnm_export(model: GNM, path: str | Path, seed: int = 0) -> float:
    """Largest |onnxruntime − torch| over both outputs of the export at ``path`` on one random input."""
    from egonav.prediction.gnm import torch_runner

    width, height = IMAGE_SIZE
    rng = np.random.default_rng(seed)
    obs = rng.standard_normal((1, 3 * (model.context_size + 1), height, width)).astype(np.float32)
    goal = rng.standard_normal((1, 3, height, width)).astype(np.float32)
    reference, exported = torch_runner(model)(obs, goal), onnx_runner(path)(obs, goal)
    return max(float(np.abs(a - b).max()) for a, b in zip(reference, exported))
