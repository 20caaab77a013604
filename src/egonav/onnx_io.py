"""ONNX export (TorchScript exporter: needs only the ``onnx`` package) and onnxruntime sessions."""

from __future__ import annotations

import warnings
from pathlib import Path

from egonav.files import atomic_path

__all__ = ["export_onnx", "ort_session"]


def export_onnx(module, inputs: tuple, path: str | Path, input_names: list[str], output_names: list[str], *,
                opset: int = 17, dynamic_axes: dict | None = None, metadata: dict[str, str] | None = None) -> Path:
    """Write ``module`` (switched to eval mode) as ONNX, atomically; ``metadata`` goes into the model's
    metadata_props."""
    import onnx
    import torch

    path = Path(path)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.onnx")
        warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export.*")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)  # shape checks traced as constants
        warnings.filterwarnings("ignore", message="Constant folding - Only steps=1")  # strided slices stay ops
        torch.onnx.export(module.eval(), inputs, str(tmp), input_names=input_names, output_names=output_names,
                          opset_version=opset, dynamo=False, dynamic_axes=dynamic_axes)
        if metadata:
            model = onnx.load(str(tmp))
            for key, value in metadata.items():
                model.metadata_props.add(key=key, value=str(value))
            onnx.save(model, str(tmp))
    return path


def ort_session(path: str | Path, threads: int | None = None, providers: list[str] | None = None):
    """An onnxruntime session with ``threads`` intra-op threads (None: the process's
    :func:`egonav.runtime.inference_threads`, else onnxruntime's default); ``providers`` default to the CPU."""
    import onnxruntime as ort

    from egonav.runtime import inference_threads

    if not Path(path).is_file():
        raise ValueError(f"{path}: ONNX model file does not exist")
    options = ort.SessionOptions()
    threads = threads if threads is not None else inference_threads()
    if threads is not None:
        options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), options, providers=providers or ["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own exception types (InvalidProtobuf, Fail, …)
        raise ValueError(f"{path}: not a readable ONNX model ({str(err).splitlines()[0]})") from None
