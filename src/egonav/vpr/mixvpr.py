"""MixVPR in plain torch: ResNet-50 through layer3 and the MixVPR aggregator, official key names.

The released checkpoints (raw state_dicts of 286 entries) load with ``strict=True``. Input: RGB resized
to exactly 320×320 (bicubic by default), ImageNet normalisation. Output: unit-L2 descriptors of
out_channels × out_rows (4096, 512 or 128), laid out channel-major.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from PIL import Image
from torch import nn
from torch.nn import functional as F

from egonav.checkpoints import CheckpointError, load_state_dict_file, strict_load
from egonav.vpr.base import check_images

if TYPE_CHECKING:
    from egonav.vpr import VprConfig

__all__ = ["MixVPR", "MixVprAggregator", "MixVprBackend", "ResNet50Trunk", "descriptor_size", "export_mixvpr_onnx", "load_mixvpr",
           "mixvpr_backend"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
INPUT_SIZE = 320


class Bottleneck(nn.Module):
    """ResNet bottleneck block (stride on the 3×3 convolution), torchvision's parameter names."""

    expansion = 4

    def __init__(self, in_channels: int, width: int, stride: int = 1) -> None:
        super().__init__()
        out = width * self.expansion
        self.conv1 = nn.Conv2d(in_channels, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, out, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or in_channels != out:
            self.downsample = nn.Sequential(nn.Conv2d(in_channels, out, 1, stride=stride, bias=False), nn.BatchNorm2d(out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        return self.relu(self.bn3(self.conv3(y)) + identity)


def _layer(in_channels: int, width: int, blocks: int, stride: int) -> nn.Sequential:
    layers = [Bottleneck(in_channels, width, stride)]
    layers += [Bottleneck(width * Bottleneck.expansion, width) for _ in range(blocks - 1)]
    return nn.Sequential(*layers)


class _Stem(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        self.layer1 = _layer(64, 64, 3, 1)
        self.layer2 = _layer(256, 128, 4, 2)
        self.layer3 = _layer(512, 256, 6, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer3(self.layer2(self.layer1(x)))


class ResNet50Trunk(nn.Module):
    """ResNet-50 cropped after layer3 (1024 channels at stride 16); parameters under ``model.``."""

    def __init__(self) -> None:
        super().__init__()
        self.model = _Stem()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x)


class _FeatureMixer(nn.Module):
    def __init__(self, size: int, mlp_ratio: int) -> None:
        super().__init__()
        self.mix = nn.Sequential(nn.LayerNorm(size), nn.Linear(size, size * mlp_ratio), nn.ReLU(),
                                 nn.Linear(size * mlp_ratio, size))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.mix(x)


class MixVprAggregator(nn.Module):
    """MixVPR's aggregator: ``mix_depth`` feature mixers over the flattened (h·w) positions, then channel
    and row projections; unit-L2 output of out_channels × out_rows, channel-major. Any input size."""

    def __init__(self, in_channels: int, in_hw: int, out_channels: int, out_rows: int, mix_depth: int, mlp_ratio: int):
        super().__init__()
        self.mix = nn.Sequential(*[_FeatureMixer(in_hw, mlp_ratio) for _ in range(mix_depth)])
        self.channel_proj = nn.Linear(in_channels, out_channels)
        self.row_proj = nn.Linear(in_hw, out_rows)

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        x = self.mix(feat.flatten(2))
        x = self.channel_proj(x.permute(0, 2, 1)).permute(0, 2, 1)
        return F.normalize(self.row_proj(x).flatten(1), p=2, dim=-1)


class MixVPR(nn.Module):
    """The full model: ``backbone`` (ResNet-50 trunk) and ``aggregator`` (MixVPR, 20×20 input map)."""

    def __init__(self, out_channels: int = 1024, out_rows: int = 4, mix_depth: int = 4, mlp_ratio: int = 1) -> None:
        super().__init__()
        self.backbone = ResNet50Trunk()
        self.aggregator = MixVprAggregator(1024, 400, out_channels, out_rows, mix_depth, mlp_ratio)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.aggregator(self.backbone(x))


def preprocess(images: Sequence[np.ndarray], resample: int = Image.BICUBIC) -> torch.Tensor:
    """RGB uint8 images → (N, 3, 320, 320) float32, ImageNet-normalised."""
    arrays = [np.asarray(Image.fromarray(img).resize((INPUT_SIZE, INPUT_SIZE), resample), dtype=np.float32) / 255.0
              for img in check_images(images)]
    x = torch.from_numpy(np.stack(arrays)).permute(0, 3, 1, 2)
    mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return ((x - mean) / std).contiguous()


class MixVprBackend:
    """Descriptor backend over a MixVPR network run by ``run`` ((N, 3, 320, 320) float32 → (N, dim)): torch
    on any device, or onnxruntime."""

    def __init__(self, run, dim: int, runtime: str) -> None:
        self._run, self.dim, self.runtime = run, int(dim), runtime
        self.name = f"mixvpr-{self.dim}"

    @classmethod
    def torch(cls, model: MixVPR, device: str = "cpu") -> MixVprBackend:
        from egonav.runtime import apply_torch_threads

        apply_torch_threads()
        model = model.eval().to(device)

        @torch.no_grad()
        def run(x: np.ndarray) -> np.ndarray:
            return model(torch.from_numpy(x).to(device)).cpu().numpy()

        return cls(run, descriptor_size(model), "torch")

    @classmethod
    def onnx(cls, path: str | Path, threads: int | None = None) -> MixVprBackend:
        from egonav.onnx_io import ort_session

        session = ort_session(path, threads)
        dim = session.get_outputs()[0].shape[1]
        return cls(lambda x: session.run(["descriptor"], {"image": x})[0], dim, "onnxruntime")

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu") -> MixVprBackend:
        return cls.torch(load_mixvpr(path), device)

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        return np.asarray(self._run(preprocess(images).numpy()), dtype=np.float32)


def descriptor_size(model: MixVPR) -> int:
    """The model's descriptor length: out_channels × out_rows."""
    return model.aggregator.channel_proj.out_features * model.aggregator.row_proj.out_features


def load_mixvpr(path: str | Path) -> MixVPR:
    """A MixVPR checkpoint loaded strictly (its descriptor size read from the key shapes)."""
    state = load_state_dict_file(path)
    try:
        out_channels = state["aggregator.channel_proj.weight"].shape[0]
        out_rows = state["aggregator.row_proj.weight"].shape[0]
    except KeyError as err:
        raise CheckpointError(f"{path}: not a MixVPR checkpoint (no key {err})") from None
    model = MixVPR(out_channels=out_channels, out_rows=out_rows)
    strict_load(model, state, f"MixVPR ({out_channels} channels × {out_rows} rows)")
    return model.eval()


def export_mixvpr_onnx(model: MixVPR, path: str | Path) -> Path:
    """Write the model (eval mode) as ONNX: input ``image`` (N, 3, 320, 320), output ``descriptor`` (N, dim)."""
    from egonav.onnx_io import export_onnx

    batch = {0: "batch"}
    return export_onnx(model, (torch.zeros(1, 3, INPUT_SIZE, INPUT_SIZE),), path, ["image"], ["descriptor"],
                       dynamic_axes={"image": batch, "descriptor": batch}, metadata={"model": "mixvpr"})


def mixvpr_backend(config: VprConfig) -> MixVprBackend:
    """Registry factory of ``mixvpr``: the model in ``config.checkpoint`` on ``config.runtime`` (onnxruntime: an
    export cached by the checkpoint's hash; torch: the CPU)."""
    from egonav.runtime import cached_export, choose_runtime

    if choose_runtime(config.runtime, "mixvpr") == "onnxruntime":
        return MixVprBackend.onnx(cached_export(config.checkpoint, "mixvpr",
                                                lambda out: export_mixvpr_onnx(load_mixvpr(config.checkpoint), out)))
    return MixVprBackend.from_checkpoint(config.checkpoint)
