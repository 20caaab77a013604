"""``vpr-sim``: a small convolutional backbone with the MixVPR aggregator, trained on egonav's simulator.

The network (``VprSimNet``) reads the RGB image resized (area averaging) to 160×120, ImageNet-normalised;
a strided 3×3 convolution to 16 channels and three strided residual stages (32, 64, 128 channels) bring
it to a 128 × 8 × 10 feature map, and the MixVPR aggregator of :mod:`egonav.vpr.mixvpr` (four feature
mixers over the 80 positions, channel projection to 64, row projection to 4) makes a unit-L2 descriptor
of 256 values. The shipped weights
(``egonav/vpr/weights/vpr_sim.safetensors``, float32, training facts in the metadata) and their ONNX
export (``vpr_sim.onnx`` beside them) are made by ``egonav train vpr`` and ``egonav export vpr-sim``
(docs/localization.md gives the commands). The backend runs the ONNX file with onnxruntime when that is
installed and the torch model otherwise (``vpr.runtime``); both give the same descriptors to 1e-4.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from egonav.files import atomic_path
from egonav.vpr.base import check_images, normalise_rows

if TYPE_CHECKING:
    from egonav.vpr import VprConfig

__all__ = ["INPUT_SIZE", "SHIPPED_ONNX", "SHIPPED_WEIGHTS", "VprSimBackend", "build_vpr_sim_net",
           "check_vpr_sim_export", "export_vpr_sim_checkpoint", "export_vpr_sim_onnx", "load_vpr_sim", "preprocess",
           "preprocess_tensor", "reduce_to_input", "vpr_sim_backend", "write_vpr_sim"]

INPUT_SIZE = (160, 120)  # width, height (px)
STAGE_CHANNELS = (16, 32, 64, 128)
OUT_CHANNELS, OUT_ROWS, MIX_DEPTH = 64, 4, 4
_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
_SCALE, _OFFSET = 1.0 / (255.0 * _STD), _MEAN / _STD  # (v / 255 − mean) / std = v·scale − offset
_WEIGHTS = resources.files("egonav.vpr") / "weights"
SHIPPED_WEIGHTS = Path(str(_WEIGHTS / "vpr_sim.safetensors"))
SHIPPED_ONNX = Path(str(_WEIGHTS / "vpr_sim.onnx"))


def feature_map_size() -> tuple[int, int]:
    """(height, width) of the backbone's output for the 160×120 input (each stage halves, rounding up)."""
    w, h = INPUT_SIZE
    for _ in STAGE_CHANNELS:
        w, h = (w + 1) // 2, (h + 1) // 2
    return h, w


def reduce_to_input(img: np.ndarray) -> np.ndarray:
    """An H×W×3 uint8 image box-averaged to the network's 160×120 (uint8)."""
    width, height = INPUT_SIZE
    factor = img.shape[0] / height
    image = Image.fromarray(img)
    if img.shape[1] / width == factor and factor.is_integer():  # 320×240: PIL's fast 2×2 box reduction
        return np.asarray(image.reduce(int(factor)))
    return np.asarray(image.resize(INPUT_SIZE, Image.BOX))


def preprocess(images: Sequence[np.ndarray]) -> np.ndarray:
    """RGB uint8 images of any one size → (N, 3, 120, 160) float32, ImageNet-normalised."""
    x = np.stack([reduce_to_input(img) for img in check_images(images)]).astype(np.float32) * _SCALE - _OFFSET
    return np.ascontiguousarray(x.transpose(0, 3, 1, 2))


def preprocess_tensor(images):
    """(N, 120, 160, 3) float torch tensor of grey levels 0–255 → (N, 3, 120, 160) normalised (training)."""
    import torch

    scale, offset = torch.from_numpy(_SCALE).to(images.device), torch.from_numpy(_OFFSET).to(images.device)
    return (images * scale - offset).permute(0, 3, 1, 2).contiguous()


def build_vpr_sim_net():
    """The untrained network (torch ``nn.Module``): ``backbone`` and ``aggregator`` (MixVPR's)."""
    from torch import nn

    from egonav.vpr.mixvpr import MixVprAggregator

    class ResidualStage(nn.Module):
        """conv3×3 stride 2 – BN – ReLU – conv3×3 – BN, plus a strided 1×1 projection of the input; ReLU."""

        def __init__(self, c_in: int, c_out: int) -> None:
            super().__init__()
            self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=2, padding=1, bias=False)
            self.bn1 = nn.BatchNorm2d(c_out)
            self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
            self.bn2 = nn.BatchNorm2d(c_out)
            self.shortcut = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=2, bias=False), nn.BatchNorm2d(c_out))
            self.relu = nn.ReLU(inplace=True)

        def forward(self, x):
            y = self.relu(self.bn1(self.conv1(x)))
            return self.relu(self.bn2(self.conv2(y)) + self.shortcut(x))

    class VprSimNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            stem = nn.Sequential(nn.Conv2d(3, STAGE_CHANNELS[0], 3, stride=2, padding=1, bias=False),
                                 nn.BatchNorm2d(STAGE_CHANNELS[0]), nn.ReLU(inplace=True))
            stages = [ResidualStage(a, b) for a, b in zip(STAGE_CHANNELS[:-1], STAGE_CHANNELS[1:])]
            self.backbone = nn.Sequential(stem, *stages)
            h, w = feature_map_size()
            self.aggregator = MixVprAggregator(STAGE_CHANNELS[-1], h * w, OUT_CHANNELS, OUT_ROWS, MIX_DEPTH, 1)

        def forward(self, x):
            return self.aggregator(self.backbone(x))

    return VprSimNet()


def write_vpr_sim(model, out: str | Path, info: dict) -> Path:
    """The network's float32 weights as safetensors with ``info`` (training facts) in the metadata; atomic."""
    from safetensors.torch import save_file

    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    out = Path(out)
    with atomic_path(out) as tmp:
        save_file(tensors, str(tmp), metadata={"model": "vpr-sim", "info": json.dumps(info, sort_keys=True)})
        os.chmod(tmp, 0o644)
    return out


def load_vpr_sim(path: str | Path | None = None):
    """(network in eval mode, metadata dict) from the shipped weights or ``path`` (CheckpointError when it
    is missing, unreadable or not a vpr-sim file)."""
    from egonav.checkpoints import CheckpointError, load_safetensors, strict_load

    path = Path(path) if path else SHIPPED_WEIGHTS
    state, meta = load_safetensors(path, "the vpr-sim weights are missing (reinstall egonav, or retrain them as "
                                         "docs/localization.md describes)")
    if meta.get("model") != "vpr-sim":
        raise CheckpointError(f"{path}: not a vpr-sim weights file (metadata model={meta.get('model')!r})")
    model = build_vpr_sim_net()
    strict_load(model, state, "vpr-sim")
    return model.eval(), meta


def export_vpr_sim_onnx(model, path: str | Path) -> Path:
    """Write the network (eval mode) as ONNX: input ``image`` (N, 3, 120, 160), output ``descriptor``."""
    import torch

    from egonav.onnx_io import export_onnx

    width, height = INPUT_SIZE
    batch = {0: "batch"}
    return export_onnx(model, (torch.zeros(1, 3, height, width),), path, ["image"], ["descriptor"],
                       dynamic_axes={"image": batch, "descriptor": batch}, metadata={"model": "vpr-sim"})


def export_vpr_sim_checkpoint(checkpoint: str | Path, out: str | Path) -> Path:
    """An ``egonav train vpr`` checkpoint → safetensors at ``out`` (training facts in the metadata) and its
    ONNX export beside it (``out`` with suffix .onnx), both atomic; returns the ONNX path."""
    import torch

    from egonav.checkpoints import CheckpointError, strict_load

    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or not {"model", "epoch", "config"} <= state.keys():
        raise CheckpointError(f"{checkpoint}: not a checkpoint written by `egonav train vpr`")
    model = build_vpr_sim_net()
    strict_load(model, state["model"], "vpr-sim")
    info = {"epochs": int(state["epoch"]) + 1, "images": state.get("images"), "scenes": state.get("scenes"),
            "train_config": state["config"]}
    out = write_vpr_sim(model, out, info)
    model, _ = load_vpr_sim(out)  # the ONNX file is made from exactly the weights the torch runtime loads
    return export_vpr_sim_onnx(model, Path(out).with_suffix(".onnx"))


def check_vpr_sim_export(weights: str | Path, onnx_file: str | Path, seed: int = 0) -> float:
    """Largest |onnxruntime − torch| descriptor difference of the two files on four random 320×240 images."""
    images = list(np.random.default_rng(seed).integers(0, 256, (4, 240, 320, 3), dtype=np.uint8))
    torch_backend, onnx_backend = VprSimBackend.torch(load_vpr_sim(weights)[0]), VprSimBackend.onnx(onnx_file)
    return float(np.abs(torch_backend.describe(images) - onnx_backend.describe(images)).max())


class VprSimBackend:
    """Descriptor backend over a vpr-sim network run by ``run`` ((N, 3, 120, 160) → (N, 256))."""

    dim = OUT_CHANNELS * OUT_ROWS
    name = f"vpr-sim-{OUT_CHANNELS * OUT_ROWS}"

    def __init__(self, run, runtime: str) -> None:
        self._run = run
        self.runtime = runtime

    @classmethod
    def torch(cls, model) -> VprSimBackend:
        import torch

        from egonav.runtime import apply_torch_threads

        apply_torch_threads()

        def run(x: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return model(torch.from_numpy(x)).numpy()

        return cls(run, "torch")

    @classmethod
    def onnx(cls, path: str | Path, threads: int | None = None) -> VprSimBackend:
        from egonav.onnx_io import ort_session

        session = ort_session(path, threads)
        return cls(lambda x: session.run(["descriptor"], {"image": x})[0], "onnxruntime")

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        return normalise_rows(self._run(preprocess(images)))


def vpr_sim_backend(config: VprConfig) -> VprSimBackend:
    """Registry factory of ``vpr-sim``: the shipped network (or ``config.checkpoint``, a safetensors file, or
    its ``.onnx`` export) on the runtime ``config.runtime`` picks. onnxruntime reads the ``.onnx`` beside the
    weights (shipped with them), or an export cached by their hash where there is none."""
    from egonav.runtime import cached_export, choose_runtime

    path = Path(config.checkpoint) if config.checkpoint else None
    if path is not None and path.suffix == ".onnx":
        if choose_runtime(config.runtime, "vpr-sim", can_export=False, onnx_file=path) != "onnxruntime":
            raise ValueError(f"{path}: an ONNX file runs only with vpr.runtime onnxruntime or auto")
        return VprSimBackend.onnx(path)
    weights = path or SHIPPED_WEIGHTS
    beside = weights.with_suffix(".onnx")
    if choose_runtime(config.runtime, "vpr-sim", onnx_file=beside) == "torch":
        return VprSimBackend.torch(load_vpr_sim(weights)[0])
    if beside.is_file():
        return VprSimBackend.onnx(beside)
    return VprSimBackend.onnx(cached_export(weights, "vpr-sim",
                                            lambda out: export_vpr_sim_onnx(load_vpr_sim(weights)[0], out)))
