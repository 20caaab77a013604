"""Loading torch checkpoints safely and strictly (used by the learned backends; imports torch)."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import torch

__all__ = ["CheckpointError", "load_safetensors", "load_state_dict_file", "strict_load"]


class CheckpointError(ValueError):
    """A checkpoint is unreadable or does not match the model; the message names the keys or the problem."""


_STORAGE_DTYPES = {
    "FloatStorage": torch.float32, "DoubleStorage": torch.float64, "HalfStorage": torch.float16,
    "BFloat16Storage": torch.bfloat16, "LongStorage": torch.int64, "IntStorage": torch.int32,
    "ShortStorage": torch.int16, "CharStorage": torch.int8, "ByteStorage": torch.uint8, "BoolStorage": torch.bool,
}


class _WeightsOnlyUnpickler(pickle.Unpickler):
    """Rebuilds tensors and plain containers from a pickled whole model without importing its classes.

    Any object of a class outside torch's tensor machinery becomes a :class:`_Stub` that records its
    state, so the weights can be read out of an official ``checkpoint["model"]`` pickle without the
    official package, and no foreign code runs.
    """

    _ALLOWED = {
        ("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_parameter"),
        ("torch._utils", "_rebuild_parameter_with_state"), ("collections", "OrderedDict"),
        ("torch", "Size"), ("torch", "device"), ("builtins", "set"), ("builtins", "frozenset"),
    }

    def __init__(self, file, storages) -> None:
        super().__init__(file)
        self._storages = storages

    def find_class(self, module: str, name: str):
        module = {"__builtin__": "builtins", "copy_reg": "copyreg"}.get(module, module)  # protocol-2 names
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        if module == "torch" and name in _STORAGE_DTYPES:
            return _STORAGE_DTYPES[name]
        return type(name, (_Stub,), {"__module__": module})

    def persistent_load(self, pid):
        return self._storages(pid)


class _Stub:
    """Stand-in for a class of the official code: keeps the state it was unpickled with."""

    def __init__(self, *args, **kwargs) -> None:
        self._args = args

    def __setstate__(self, state) -> None:
        self.__dict__["_state"] = state

    def __call__(self, *args, **kwargs):  # e.g. a reduce function; keep its arguments
        return _Stub(*args)


def _state_of_stub_module(obj, prefix: str = "") -> dict[str, torch.Tensor]:
    """Walk a stubbed nn.Module (its _parameters, _buffers, _modules) into a flat state_dict."""
    state = getattr(obj, "_state", None)
    if not isinstance(state, dict):
        return {}
    out: dict[str, torch.Tensor] = {}
    for group in ("_parameters", "_buffers"):
        for name, tensor in (state.get(group) or {}).items():
            if tensor is not None and name not in state.get("_non_persistent_buffers_set", set()):
                out[prefix + name] = tensor.detach() if isinstance(tensor, torch.Tensor) else tensor
    for name, child in (state.get("_modules") or {}).items():
        if child is not None:
            out.update(_state_of_stub_module(child, f"{prefix}{name}."))
    return out


def _load_pickled_model(path: Path) -> dict[str, torch.Tensor]:
    """Read the tensors of a whole pickled model (torch zip format) without its classes."""
    with zipfile.ZipFile(path) as archive:
        root = next(n.split("/")[0] for n in archive.namelist())
        data_name = f"{root}/data.pkl"

        def storage(pid):
            _, dtype, key, _location, _numel = pid
            raw = bytearray(archive.read(f"{root}/data/{key}"))
            untyped = torch.frombuffer(raw, dtype=torch.uint8).untyped_storage() if raw else torch.UntypedStorage(0)
            return torch.storage.TypedStorage(wrap_storage=untyped, dtype=dtype, _internal=True)

        with archive.open(data_name) as f:
            obj = _WeightsOnlyUnpickler(f, storage).load()
    return obj


def load_safetensors(path: str | Path, missing: str) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """(tensors, metadata) of a safetensors file; CheckpointError with ``missing`` appended when there is no
    such file, naming the file when it is unreadable."""
    from safetensors import safe_open

    if not Path(path).is_file():
        raise CheckpointError(f"{path}: {missing}")
    try:
        with safe_open(str(path), framework="pt") as f:
            return {k: f.get_tensor(k) for k in f.keys()}, dict(f.metadata() or {})
    except Exception as err:  # safetensors raises its own SafetensorError (not an OSError) on corrupt files
        raise CheckpointError(f"{path}: not a readable safetensors file ({err})") from None


def load_state_dict_file(path: str | Path, *, model_key: str = "model") -> dict[str, torch.Tensor]:
    """A flat state_dict from a checkpoint file.

    Accepts a plain state_dict, a dict with ``state_dict`` (Lightning-style) or a dict holding a whole
    pickled model under ``model_key`` (the official GNM release), whose weights are read without its
    classes. ``module.`` prefixes (DataParallel) are stripped.

    Raises:
        CheckpointError: the file is missing, truncated or holds no tensors.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file does not exist")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, AttributeError, TypeError, OSError, EOFError, ValueError):
        if not zipfile.is_zipfile(path):  # torch's own message advises unsafe loading: not passed on
            raise CheckpointError(f"{path}: not a readable torch checkpoint (truncated, corrupt, or not a "
                                  "checkpoint file)") from None
        try:
            obj = _load_pickled_model(path)
        except (zipfile.BadZipFile, KeyError, pickle.UnpicklingError, EOFError, StopIteration) as err2:
            raise CheckpointError(f"{path}: not a readable torch checkpoint: {err2}") from None
    if isinstance(obj, dict) and isinstance(obj.get(model_key), dict):
        obj = obj[model_key]  # our own training checkpoints: {"model": state_dict, "optimizer": …, "epoch": …}
    elif isinstance(obj, dict) and model_key in obj and not isinstance(obj[model_key], torch.Tensor):
        obj = _state_of_stub_module(obj[model_key])
    elif isinstance(obj, dict) and isinstance(obj.get("state_dict"), dict):
        obj = obj["state_dict"]
    if isinstance(obj, _Stub):
        obj = _state_of_stub_module(obj)
    if not isinstance(obj, dict) or not obj or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise CheckpointError(f"{path}: holds no state_dict of tensors")
    return {k.removeprefix("module."): v for k, v in obj.items()}


def strict_load(model: torch.nn.Module, state: dict[str, torch.Tensor], what: str) -> None:
    """``load_state_dict(strict=True)`` with an error that names missing, unexpected and mis-shaped keys."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = sorted(f"{k}: checkpoint {tuple(state[k].shape)}, model {tuple(own[k].shape)}"
                    for k in set(own) & set(state) if tuple(state[k].shape) != tuple(own[k].shape))
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"{len(missing)} missing keys (e.g. {', '.join(missing[:5])})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected keys (e.g. {', '.join(unexpected[:5])})")
        if shapes:
            parts.append(f"{len(shapes)} keys of another shape (e.g. {'; '.join(shapes[:3])})")
        raise CheckpointError(f"checkpoint does not match {what}: " + "; ".join(parts))
    model.load_state_dict(state, strict=True)
