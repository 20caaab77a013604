"""What runs a learned model: torch, or onnxruntime on an ONNX export made once and kept in a cache.

Every learned backend (gnm, gnm-sim, vpr-sim, mixvpr, dformerv2) has a ``runtime`` setting in its stage's
configuration: ``torch``, ``onnxruntime`` or ``auto`` (onnxruntime when it is installed and an ONNX model
exists or can be exported, torch otherwise). An export is written once per weights file into
:func:`export_cache_dir`, named by the kind of model and the SHA-256 of the weights' bytes, atomically (a
benchmark's workers may race to write it; each reads a complete file), and reused by every later process.

Inference threads are a process setting (:func:`set_threads`): benchmark workers run one thread each so
that two workers on two cores do not oversubscribe them; torch and every onnxruntime session made after
the call use it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path

from egonav.params import param
from egonav.registry import BackendUnavailableError

__all__ = ["RUNTIMES", "apply_torch_threads", "cached_export", "choose_runtime", "export_cache_dir", "file_digest",
           "importable", "inference_threads", "runtime_param", "set_threads", "torch_function"]

RUNTIMES = ("auto", "onnxruntime", "torch")
EXPORT_FORMAT = "1"
"""Bumped when an export of the same weights would differ (a new exporter setting); part of the cache key."""

_threads: int | None = None


def runtime_param(model: str):
    """The ``runtime`` field of a stage configuration whose learned backends include ``model``."""
    return param("auto", doc=f"what runs {model}: onnxruntime (an ONNX export, made once and cached), torch, or "
                 "auto (onnxruntime when installed, torch otherwise)", source="our choice", choices=RUNTIMES)


def importable(module: str) -> bool:
    """Whether ``module`` can be imported here (without importing it)."""
    return importlib.util.find_spec(module) is not None


def choose_runtime(requested: str, model: str, *, can_export: bool = True, onnx_file: Path | None = None) -> str:
    """``'torch'`` or ``'onnxruntime'`` for ``requested`` (one of :data:`RUNTIMES`). onnxruntime needs the
    package and an ONNX model: ``onnx_file`` when it exists, else an export (``can_export``: torch and onnx
    installed). ``auto`` falls back to torch; an explicit choice that cannot run raises
    :class:`BackendUnavailableError` naming what to install."""
    if requested not in RUNTIMES:
        raise ValueError(f"unknown runtime {requested!r}; allowed: {', '.join(RUNTIMES)}")
    have_onnx_model = (onnx_file is not None and onnx_file.is_file()) or (
        can_export and importable("torch") and importable("onnx"))
    if requested == "auto":
        requested = "onnxruntime" if importable("onnxruntime") and have_onnx_model else "torch"
    if requested == "onnxruntime":
        if not importable("onnxruntime"):
            raise BackendUnavailableError(f"{model} on onnxruntime needs onnxruntime, which is not installed: "
                                          "pip install 'egonav[onnx]'")
        if not have_onnx_model:
            raise BackendUnavailableError(f"{model} on onnxruntime needs an ONNX export, made with torch and onnx, "
                                          "which are not both installed: pip install 'egonav[torch,onnx]'")
    elif not importable("torch"):
        raise BackendUnavailableError(f"{model} on torch needs torch, which is not installed: "
                                      "pip install 'egonav[torch]' (or run it on onnxruntime)")
    return requested


def export_cache_dir() -> Path:
    """Where ONNX exports are kept: ``$EGONAV_CACHE_DIR/onnx``, else ``$XDG_CACHE_HOME/egonav/onnx``, else
    ``~/.cache/egonav/onnx``."""
    if os.environ.get("EGONAV_CACHE_DIR"):
        return Path(os.environ["EGONAV_CACHE_DIR"]) / "onnx"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "egonav" / "onnx"


def file_digest(path: str | Path) -> str:
    """SHA-256 (hex) of the file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def cached_export(weights: str | Path, kind: str, export: Callable[[Path], object]) -> Path:
    """The ONNX export of the weights file ``weights`` as model ``kind`` (e.g. ``'gnm-sim'``,
    ``'dformerv2-240x320'``): read from the cache when there, else written there by ``export(path)``
    (which must write atomically, as :func:`egonav.onnx_io.export_onnx` does)."""
    if not Path(weights).is_file():
        raise ValueError(f"{weights}: checkpoint file does not exist")
    key = hashlib.sha256(f"{file_digest(weights)}/{kind}/{EXPORT_FORMAT}".encode()).hexdigest()[:20]
    path = export_cache_dir() / f"{kind}-{key}.onnx"
    if not path.is_file():
        export(path)
    return path


def set_threads(threads: int) -> None:
    """Run inference on ``threads`` intra-op threads in this process (torch now, onnxruntime sessions made
    from now on)."""
    global _threads
    if threads < 1:
        raise ValueError(f"inference threads must be ≥ 1, got {threads}")
    _threads = int(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(_threads)


def inference_threads() -> int | None:
    """The thread count :func:`set_threads` chose (``$EGONAV_THREADS`` before any call), None: the runtimes'
    own defaults."""
    if _threads is None and os.environ.get("EGONAV_THREADS"):
        set_threads(int(os.environ["EGONAV_THREADS"]))
    return _threads


def apply_torch_threads() -> None:
    """Give torch the chosen thread count (a torch runner calls this when it is built)."""
    threads = inference_threads()
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


def torch_function(module, outputs: int = 1) -> Callable:
    """A torch ``module`` as a NumPy function: eval mode, no gradient, arrays in and out (``outputs`` > 1: the
    module returns that many tensors, the function a tuple of arrays)."""
    import numpy as np
    import torch

    module = module.eval()

    def run(*arrays):
        with torch.no_grad():
            result = module(*(torch.from_numpy(np.ascontiguousarray(a)) for a in arrays))
        return tuple(r.numpy() for r in result) if outputs > 1 else result.numpy()

    return run
