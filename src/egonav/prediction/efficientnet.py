"""EfficientNet-B0 in plain torch with the module names of the released ViNT and NoMaD checkpoints.

The layout is that of ``efficientnet_pytorch`` 0.7.1 built by name for 224-pixel images: ``_conv_stem``,
``_bn0``, ``_blocks.0–15`` (MBConv: ``_expand_conv``/``_bn0`` where the expansion is not 1, ``_depthwise_conv``,
``_bn1``, ``_se_reduce``/``_se_expand`` with biases, ``_project_conv``, ``_bn2``), ``_conv_head``, ``_bn1`` and
an unused ``_fc`` (1280→1000) that the checkpoints carry. BatchNorm eps 1e-3, Swish activations, a skip
connection where a block keeps its stride 1 and width. The padding is fixed as that 224-pixel build fixes
it, whatever the input size: a 3×3 stride-2 convolution pads (left, right, top, bottom) = (0, 1, 0, 1), a
5×5 stride-2 one (1, 2, 1, 2), a stride-1 one k//2 on every side. ``norm`` makes the normalisation layers
(NoMaD replaces every BatchNorm by ``GroupNorm(C // 16, C)``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["EfficientNetB0", "MBConvBlock", "batch_norm", "group_norm"]

FEATURES = 1280
# (repeats, kernel, stride, expansion, in, out) of B0's seven stages; squeeze-excitation ratio 0.25
B0_STAGES = ((1, 3, 1, 1, 32, 16), (2, 3, 2, 6, 16, 24), (2, 5, 2, 6, 24, 40), (3, 3, 2, 6, 40, 80),
             (3, 5, 1, 6, 80, 112), (4, 5, 2, 6, 112, 192), (1, 3, 1, 6, 192, 320))
SE_RATIO = 0.25

Norm = Callable[[int], nn.Module]


def batch_norm(channels: int) -> nn.Module:
    """EfficientNet's BatchNorm: eps 1e-3, momentum 0.01."""
    return nn.BatchNorm2d(channels, eps=1e-3, momentum=0.01)


def group_norm(channels: int) -> nn.Module:
    """NoMaD's replacement of every BatchNorm: ``GroupNorm(C // 16, C)``, eps 1e-5."""
    return nn.GroupNorm(channels // 16, channels)


def _fixed_padding(kernel: int, stride: int) -> tuple[int, int, int, int]:
    """(left, right, top, bottom) of the 224-pixel build's "same" padding."""
    if stride == 1:
        return (kernel // 2,) * 4
    extra = kernel - 2  # (out − 1)·2 + k − in for the even sizes of that build
    return (extra // 2, extra - extra // 2) * 2


class _PaddedConv(nn.Conv2d):
    """A Conv2d whose input is padded as the 224-pixel build pads it (no padding inside the convolution)."""

    def __init__(self, inp: int, out: int, kernel: int, stride: int = 1, groups: int = 1, bias: bool = False) -> None:
        super().__init__(inp, out, kernel, stride, padding=0, groups=groups, bias=bias)
        self.fixed_padding = _fixed_padding(kernel, stride) if kernel > 1 else (0, 0, 0, 0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(F.pad(x, self.fixed_padding) if any(self.fixed_padding) else x)


class MBConvBlock(nn.Module):
    """Mobile inverted bottleneck with squeeze-excitation (efficientnet_pytorch's names)."""

    def __init__(self, inp: int, out: int, kernel: int, stride: int, expansion: int, norm: Norm) -> None:
        super().__init__()
        hidden = inp * expansion
        self.expands = expansion != 1
        if self.expands:
            self._expand_conv = _PaddedConv(inp, hidden, 1)
            self._bn0 = norm(hidden)
        self._depthwise_conv = _PaddedConv(hidden, hidden, kernel, stride, groups=hidden)
        self._bn1 = norm(hidden)
        squeezed = max(1, int(inp * SE_RATIO))
        self._se_reduce = _PaddedConv(hidden, squeezed, 1, bias=True)
        self._se_expand = _PaddedConv(squeezed, hidden, 1, bias=True)
        self._project_conv = _PaddedConv(hidden, out, 1)
        self._bn2 = norm(out)
        self.skip = stride == 1 and inp == out

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        x = F.silu(self._bn0(self._expand_conv(inputs))) if self.expands else inputs
        x = F.silu(self._bn1(self._depthwise_conv(x)))
        squeeze = self._se_expand(F.silu(self._se_reduce(F.adaptive_avg_pool2d(x, 1))))
        x = self._bn2(self._project_conv(torch.sigmoid(squeeze) * x))
        return x + inputs if self.skip else x


class EfficientNetB0(nn.Module):
    """EfficientNet-B0 taking ``in_channels``; :meth:`pooled` gives the (B, 1280) features ViNT and NoMaD use."""

    def __init__(self, in_channels: int = 3, norm: Norm = batch_norm) -> None:
        super().__init__()
        self._conv_stem = _PaddedConv(in_channels, 32, 3, 2)
        self._bn0 = norm(32)
        blocks = []
        for repeats, kernel, stride, expansion, inp, out in B0_STAGES:
            for i in range(repeats):
                blocks.append(MBConvBlock(inp if i == 0 else out, out, kernel, stride if i == 0 else 1, expansion, norm))
        self._blocks = nn.ModuleList(blocks)
        self._conv_head = _PaddedConv(320, FEATURES, 1)
        self._bn1 = norm(FEATURES)
        self._fc = nn.Linear(FEATURES, 1000)  # the classifier of the 224-pixel build: in the checkpoints, unused

    def extract_features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in_channels, H, W) → the (B, 1280, h, w) map before pooling."""
        x = F.silu(self._bn0(self._conv_stem(x)))
        for block in self._blocks:
            x = block(x)
        return F.silu(self._bn1(self._conv_head(x)))

    def pooled(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in_channels, H, W) → (B, 1280): the feature map averaged over space."""
        return torch.flatten(F.adaptive_avg_pool2d(self.extract_features(x), 1), 1)
