"""DFormerv2 RGB-D semantic segmentation (encoder S/B/L + LightHam head) in plain torch.

The module and parameter names follow the official checkpoints (``backbone.*``, ``decode_head.*``), so
they load with ``strict=True``; there is no mmcv, mmengine or timm, and nothing is moved to a device
behind the caller's back. Shapes and formulas (reference sheet, section 2):

* inputs ``rgb`` and ``depth``, both (B, 3, H, W), already encoded (``egonav.perception.dformerv2_segmenter``
  has the official encodings); the encoder reads only ``depth[:, :1]``;
* encoder outputs at strides 4, 8, 16, 32; tensors are channels-last (B, h, w, C) inside the stages;
* every block adds a geometry prior to its attention logits: ``w0·|Δposition|·decay + w1·|Δdepth|·decay``
  along rows and along columns (stages 1–3, decomposed attention) or over all token pairs (stage 4),
  with a rotary rotation of queries and keys over the flattened token index;
* the head resizes stages 2–4 to stride 8, concatenates, squeezes to 512 channels, runs one NMF
  "hamburger" (rank 64, 7 multiplicative-update steps in eval) and classifies at stride 8;
  :meth:`DFormerV2.forward` upsamples the logits bilinearly to the input size.

NMF bases. The official head draws fresh ``torch.rand`` bases on every forward pass, so its output
changes from call to call. Here the bases are a fixed, L2-normalised buffer drawn from a seeded generator
(deterministic outputs, exportable to ONNX); :meth:`DFormerV2.set_nmf_bases` injects others (the
conformance test injects the fixture's) and ``random_bases=True`` restores the official behaviour.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from egonav.checkpoints import CheckpointError, load_state_dict_file, strict_load
from egonav.perception.dformerv2_labels import DATASETS

__all__ = ["VARIANTS", "DFormerV2", "DFormerV2Spec", "export_dformerv2_onnx", "identify", "load_dformerv2"]


@dataclass(frozen=True)
class DFormerV2Spec:
    """One encoder size (official values)."""

    embed_dims: tuple[int, int, int, int]
    depths: tuple[int, int, int, int]
    num_heads: tuple[int, int, int, int]
    heads_ranges: tuple[int, int, int, int]
    layerscale: tuple[bool, bool, bool, bool]
    mlp_ratios: tuple[float, float, float, float] = (4, 4, 3, 3)
    init_value: float = 2.0
    layer_init_value: float = 1e-6


VARIANTS = {
    "S": DFormerV2Spec((64, 128, 256, 512), (3, 4, 18, 4), (4, 4, 8, 16), (4, 4, 6, 6), (False,) * 4),
    "B": DFormerV2Spec((80, 160, 320, 512), (4, 8, 25, 8), (5, 5, 10, 16), (5, 5, 6, 6), (False, False, True, True)),
    "L": DFormerV2Spec((112, 224, 448, 640), (4, 8, 25, 8), (7, 7, 14, 20), (6, 6, 6, 6), (False, False, True, True)),
}


class _DepthwiseConv(nn.Module):
    """Depthwise k×k convolution on channels-last tensors (B, h, w, C)."""

    def __init__(self, dim: int, kernel: int) -> None:
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, kernel, 1, kernel // 2, groups=dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.dwconv(x.permute(0, 3, 1, 2)).permute(0, 2, 3, 1)


class PatchEmbed(nn.Module):
    """Four 3×3 convolutions, stride 4 in total, to channels-last (B, H/4, W/4, C)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        self.proj = nn.Sequential(
            nn.Conv2d(3, half, 3, 2, 1), nn.BatchNorm2d(half), nn.GELU(),
            nn.Conv2d(half, half, 3, 1, 1), nn.BatchNorm2d(half), nn.GELU(),
            nn.Conv2d(half, dim, 3, 2, 1), nn.BatchNorm2d(dim), nn.GELU(),
            nn.Conv2d(dim, dim, 3, 1, 1), nn.BatchNorm2d(dim),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).permute(0, 2, 3, 1)


class PatchMerging(nn.Module):
    """3×3 stride-2 convolution and batch norm between stages (channels-last in and out)."""

    def __init__(self, dim: int, out_dim: int) -> None:
        super().__init__()
        self.reduction = nn.Conv2d(dim, out_dim, 3, 2, 1)
        self.norm = nn.BatchNorm2d(out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(self.reduction(x.permute(0, 3, 1, 2))).permute(0, 2, 3, 1)


class GeometryPrior(nn.Module):
    """Per-block rotary tables and the position + depth decay added to the attention logits."""

    def __init__(self, dim: int, num_heads: int, init_value: float, heads_range: float) -> None:
        super().__init__()
        angle = 1.0 / (10000 ** torch.linspace(0, 1, dim // num_heads // 2))
        self.weight = nn.Parameter(torch.ones(2, 1, 1, 1))
        self.register_buffer("angle", angle.unsqueeze(-1).repeat(1, 2).flatten())
        heads = torch.arange(num_heads, dtype=torch.float)
        self.register_buffer("decay", torch.log(1 - 2 ** (-init_value - heads_range * heads / num_heads)))

    def rotation(self, h: int, w: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(sin, cos), each (h, w, head_dim), of the flattened token index times the angles."""
        phase = torch.arange(h * w).to(self.decay)[:, None] * self.angle[None, :]
        return torch.sin(phase).reshape(h, w, -1), torch.cos(phase).reshape(h, w, -1)

    def _line_decay(self, n: int) -> torch.Tensor:
        index = torch.arange(n).to(self.decay)
        return (index[:, None] - index[None, :]).abs() * self.decay[:, None, None]  # (heads, n, n)

    def along_rows_and_columns(self, depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Priors for attention along each column (B, heads, w, h, h) and each row (B, heads, h, w, w);
        ``depth`` is (B, 1, h, w)."""
        decay = self.decay[:, None, None, None]
        cols = depth.transpose(-2, -1)
        depth_h = (cols[..., :, None] - cols[..., None, :]).abs() * decay
        depth_w = (depth[..., :, None] - depth[..., None, :]).abs() * decay
        h, w = depth.shape[-2:]
        prior_h = self.weight[0] * self._line_decay(h)[None, :, None] + self.weight[1] * depth_h
        prior_w = self.weight[0] * self._line_decay(w)[None, :, None] + self.weight[1] * depth_w
        return prior_h, prior_w

    def over_all_pairs(self, depth: torch.Tensor) -> torch.Tensor:
        """Prior over all token pairs (B, heads, h·w, h·w); ``depth`` is (B, 1, h, w)."""
        b, _, h, w = depth.shape
        rows, cols = torch.meshgrid(torch.arange(h).to(self.decay), torch.arange(w).to(self.decay), indexing="ij")
        grid = torch.stack([rows, cols], dim=-1).reshape(h * w, 2)
        position = (grid[:, None, :] - grid[None, :, :]).abs().sum(-1) * self.decay[:, None, None]
        flat = depth.reshape(b, h * w, 1)
        depth_term = (flat[:, :, None, :] - flat[:, None, :, :]).abs().sum(-1).unsqueeze(1) * self.decay[None, :, None, None]
        return self.weight[0] * position + self.weight[1] * depth_term


def _rotate(x: torch.Tensor, sin: torch.Tensor, cos: torch.Tensor) -> torch.Tensor:
    """Rotary rotation of interleaved pairs (x0, x1) → (x0·cos − x1·sin, x1·cos + x0·sin) on the last axis."""
    even, odd = x[..., ::2], x[..., 1::2]
    return x * cos + torch.stack([-odd, even], dim=-1).flatten(-2) * sin


class GeometryAttention(nn.Module):
    """Geometry self-attention: decomposed (along rows, then columns) or full, plus a 5×5 depthwise
    convolution of the values (``lepe``)."""

    def __init__(self, dim: int, num_heads: int, decomposed: bool) -> None:
        super().__init__()
        self.num_heads, self.decomposed = num_heads, decomposed
        self.scaling = (dim // num_heads) ** -0.5
        self.q_proj = nn.Linear(dim, dim)
        self.k_proj = nn.Linear(dim, dim)
        self.v_proj = nn.Linear(dim, dim)
        self.lepe = _DepthwiseConv(dim, 5)
        self.out_proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, geo: GeometryPrior, depth: torch.Tensor) -> torch.Tensor:
        b, h, w, c = x.shape
        n = self.num_heads
        v = self.v_proj(x)
        lepe = self.lepe(v)
        sin, cos = geo.rotation(h, w)
        q = _rotate(self.q_proj(x).view(b, h, w, n, -1).permute(0, 3, 1, 2, 4), sin, cos)  # (b, n, h, w, d)
        k = _rotate((self.k_proj(x) * self.scaling).view(b, h, w, n, -1).permute(0, 3, 1, 2, 4), sin, cos)
        if self.decomposed:
            prior_h, prior_w = geo.along_rows_and_columns(depth)
            q_rows, k_rows = q.transpose(1, 2), k.transpose(1, 2)  # (b, h, n, w, d)
            v_rows = v.view(b, h, w, n, -1).permute(0, 1, 3, 2, 4)
            out = torch.softmax(q_rows @ k_rows.transpose(-1, -2) + prior_w.transpose(1, 2), -1) @ v_rows
            q_cols, k_cols = q.permute(0, 3, 1, 2, 4), k.permute(0, 3, 1, 2, 4)  # (b, w, n, h, d)
            v_cols = out.permute(0, 3, 2, 1, 4)
            out = torch.softmax(q_cols @ k_cols.transpose(-1, -2) + prior_h.transpose(1, 2), -1) @ v_cols
            out = out.permute(0, 3, 1, 2, 4).flatten(-2, -1)  # (b, h, w, c)
        else:
            prior = geo.over_all_pairs(depth)
            v_all = v.view(b, h, w, n, -1).permute(0, 3, 1, 2, 4).flatten(2, 3)
            scores = q.flatten(2, 3) @ k.flatten(2, 3).transpose(-1, -2) + prior
            out = (torch.softmax(scores, -1) @ v_all).transpose(1, 2).reshape(b, h, w, c)
        return self.out_proj(out + lepe)


class FeedForward(nn.Module):
    """fc1 → GELU → y + depthwise 3×3(y) → fc2."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)
        self.dwconv = _DepthwiseConv(hidden, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.gelu(self.fc1(x))
        return self.fc2(y + self.dwconv(y))


class Block(nn.Module):
    def __init__(self, dim: int, num_heads: int, hidden: int, decomposed: bool, layerscale: bool,
                 spec: DFormerV2Spec, heads_range: float) -> None:
        super().__init__()
        self.layer_norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.layer_norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.Attention = GeometryAttention(dim, num_heads, decomposed)
        self.ffn = FeedForward(dim, hidden)
        self.cnn_pos_encode = _DepthwiseConv(dim, 3)
        self.Geo = GeometryPrior(dim, num_heads, spec.init_value, heads_range)
        self.layerscale = layerscale
        if layerscale:
            self.gamma_1 = nn.Parameter(spec.layer_init_value * torch.ones(1, 1, 1, dim))
            self.gamma_2 = nn.Parameter(spec.layer_init_value * torch.ones(1, 1, 1, dim))

    def forward(self, x: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """``depth``: (B, 1, h, w), the depth channel resized to this stage."""
        x = x + self.cnn_pos_encode(x)
        attention = self.Attention(self.layer_norm1(x), self.Geo, depth)
        x = x + (self.gamma_1 * attention if self.layerscale else attention)
        ffn = self.ffn(self.layer_norm2(x))
        return x + (self.gamma_2 * ffn if self.layerscale else ffn)


class Stage(nn.Module):
    def __init__(self, index: int, spec: DFormerV2Spec) -> None:
        super().__init__()
        dim = spec.embed_dims[index]
        self.blocks = nn.ModuleList(
            Block(dim, spec.num_heads[index], int(spec.mlp_ratios[index] * dim), decomposed=index != 3,
                  layerscale=spec.layerscale[index], spec=spec, heads_range=spec.heads_ranges[index])
            for _ in range(spec.depths[index]))
        self.downsample = PatchMerging(dim, spec.embed_dims[index + 1]) if index < 3 else None

    def forward(self, x: torch.Tensor, depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(stage output, input of the next stage), channels-last; ``depth`` is (B, 1, H, W) full size."""
        resized = F.interpolate(depth, size=x.shape[1:3], mode="bilinear", align_corners=False)
        for block in self.blocks:
            x = block(x, resized)
        return x, (self.downsample(x) if self.downsample is not None else x)


class DFormerV2Encoder(nn.Module):
    def __init__(self, spec: DFormerV2Spec) -> None:
        super().__init__()
        self.patch_embed = PatchEmbed(spec.embed_dims[0])
        self.layers = nn.ModuleList(Stage(i, spec) for i in range(4))
        self.extra_norms = nn.ModuleList(nn.LayerNorm(d) for d in spec.embed_dims[1:])

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> list[torch.Tensor]:
        """Four NCHW feature maps at strides 4, 8, 16, 32 (stages 2–4 layer-normalised)."""
        x, d = self.patch_embed(rgb), depth[:, :1]
        outputs = []
        for i, stage in enumerate(self.layers):
            out, x = stage(x, d)
            if i > 0:
                out = self.extra_norms[i - 1](out)
            outputs.append(out.permute(0, 3, 1, 2).contiguous())
        return outputs


class ConvModule(nn.Module):
    """1×1 convolution, optionally batch norm (then the convolution has no bias) and ReLU."""

    def __init__(self, inp: int, out: int, norm: bool = True, relu: bool = True) -> None:
        super().__init__()
        self.conv = nn.Conv2d(inp, out, 1, bias=not norm)
        if norm:
            self.bn = nn.BatchNorm2d(out)
        self.norm, self.relu = norm, relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.conv(x)
        if self.norm:
            x = self.bn(x)
        return F.relu(x) if self.relu else x


class Hamburger(nn.Module):
    """ham_in (1×1 conv + ReLU) → NMF reconstruction → ham_out (1×1 conv + BN); ReLU(x + ·)."""

    def __init__(self, channels: int, rank: int = 64, eval_steps: int = 7, train_steps: int = 6) -> None:
        super().__init__()
        self.ham_in = ConvModule(channels, channels, norm=False, relu=False)
        self.ham_out = ConvModule(channels, channels, norm=True, relu=False)
        self.eval_steps, self.train_steps = eval_steps, train_steps
        self.random_bases = False
        generator = torch.Generator().manual_seed(0)
        self.register_buffer("bases", F.normalize(torch.rand(1, channels, rank, generator=generator), dim=1),
                             persistent=False)

    def nmf(self, x: torch.Tensor) -> torch.Tensor:
        """Non-negative reconstruction of x (B, C, H, W) ≈ bases (C, R) · coef (R, H·W)."""
        b, c, h, w = x.shape
        flat = x.view(b, c, h * w)
        if self.random_bases:
            bases = F.normalize(torch.rand(b, c, self.bases.shape[-1], device=x.device, dtype=x.dtype), dim=1)
        else:
            bases = self.bases.repeat(b, 1, 1)
        coef = torch.softmax(flat.transpose(1, 2) @ bases, dim=-1)  # (B, N, R)
        for _ in range(self.train_steps if self.training else self.eval_steps):
            coef = coef * (flat.transpose(1, 2) @ bases) / (coef @ (bases.transpose(1, 2) @ bases) + 1e-6)
            bases = bases * (flat @ coef) / (bases @ (coef.transpose(1, 2) @ coef) + 1e-6)
        coef = coef * (flat.transpose(1, 2) @ bases) / (coef @ (bases.transpose(1, 2) @ bases) + 1e-6)
        return (bases @ coef.transpose(1, 2)).view(b, c, h, w)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.ham_out(self.nmf(F.relu(self.ham_in(x)))))


class LightHamHead(nn.Module):
    def __init__(self, in_channels: tuple[int, ...], channels: int, num_classes: int, ham_channels: int = 512) -> None:
        super().__init__()
        self.conv_seg = nn.Conv2d(channels, num_classes, 1)  # registered first, as in the checkpoints
        self.squeeze = ConvModule(sum(in_channels), ham_channels)
        self.hamburger = Hamburger(ham_channels)
        self.align = ConvModule(ham_channels, channels)
        self.dropout = nn.Dropout2d(0.1)

    def forward(self, features: list[torch.Tensor]) -> torch.Tensor:
        """Logits (B, classes, H/8, W/8) from the stride 8, 16 and 32 maps."""
        size = features[1].shape[2:]
        x = torch.cat([F.interpolate(f, size=size, mode="bilinear", align_corners=False) for f in features[1:]], 1)
        return self.conv_seg(self.dropout(self.align(self.hamburger(self.squeeze(x)))))


class DFormerV2(nn.Module):
    """Encoder + LightHam head; ``variant`` in S/B/L, ``dataset`` NYUDepthv2 (40 classes) or SUNRGBD (37)."""

    def __init__(self, variant: str = "S", dataset: str = "NYUDepthv2") -> None:
        super().__init__()
        if variant not in VARIANTS or dataset not in DATASETS:
            raise ValueError(f"unknown DFormerv2 {variant!r}/{dataset!r}: sizes {sorted(VARIANTS)}, datasets {sorted(DATASETS)}")
        spec, data = VARIANTS[variant], DATASETS[dataset]
        self.variant, self.dataset = variant, dataset
        self.backbone = DFormerV2Encoder(spec)
        self.decode_head = LightHamHead(spec.embed_dims[1:], data.decoder_channels[variant], data.num_classes)

    @property
    def num_classes(self) -> int:
        return DATASETS[self.dataset].num_classes

    def set_nmf_bases(self, bases: torch.Tensor | None) -> None:
        """Use fixed NMF bases (1, 512, 64), L2-normalised along the 512 axis; ``None`` draws fresh
        random bases on every call, as the official head does."""
        ham = self.decode_head.hamburger
        if bases is None:
            ham.random_bases = True
            return
        if tuple(bases.shape) != tuple(ham.bases.shape):
            raise ValueError(f"NMF bases must have shape {tuple(ham.bases.shape)}, got {tuple(bases.shape)}")
        ham.bases = bases.to(ham.bases)
        ham.random_bases = False

    def lowres_logits(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return self.decode_head(self.backbone(rgb, depth))

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """Logits (B, classes, H, W) for encoded inputs (B, 3, H, W)."""
        return F.interpolate(self.lowres_logits(rgb, depth), size=rgb.shape[2:], mode="bilinear", align_corners=False)


def identify(state: dict[str, torch.Tensor]) -> tuple[str, str]:
    """(variant, dataset) of a DFormerv2 state_dict from its key shapes."""
    try:
        stem = state["backbone.patch_embed.proj.0.weight"].shape[0]
        classes, channels = state["decode_head.conv_seg.weight"].shape[:2]
    except KeyError as err:
        raise CheckpointError(f"not a DFormerv2 segmentation checkpoint (no key {err})") from None
    variant = {v.embed_dims[0] // 2: name for name, v in VARIANTS.items()}.get(stem)
    dataset = {d.num_classes: name for name, d in DATASETS.items()}.get(classes)
    if variant is None or dataset is None:
        raise CheckpointError(f"DFormerv2 checkpoint with stem width {stem} and {classes} classes matches no "
                              f"known size (stem 32/40/56 = S/B/L) or label set (40 NYUDepthv2, 37 SUNRGBD)")
    return variant, dataset


def load_dformerv2(path, variant: str | None = None, dataset: str | None = None) -> DFormerV2:
    """Load an official DFormerv2 checkpoint strictly. Size and label set come from the key shapes; when
    given, they must agree with them."""
    state = load_state_dict_file(path)
    found = identify(state)
    for wanted, actual, what in ((variant, found[0], "size"), (dataset, found[1], "label set")):
        if wanted is not None and wanted != actual:
            raise CheckpointError(f"{path}: checkpoint {what} is {actual}, expected {wanted}")
    model = DFormerV2(*found)
    strict_load(model, state, f"DFormerv2-{found[0]} ({found[1]})")
    return model.eval()


def export_dformerv2_onnx(model: DFormerV2, path, height: int, width: int, opset: int = 17):
    """Write ``model`` with its fixed NMF bases as ONNX for one input size (the rotary tables and decay
    masks depend on it): inputs ``rgb``, ``depth`` (1, 3, height, width) encoded, output ``logits``
    (1, classes, height/8, width/8). The size, label set and variant go into the metadata."""
    from egonav.onnx_io import export_onnx

    if height < 32 or width < 32:
        raise ValueError(f"DFormerv2 export size must be at least 32×32 (stride 32), got {height}×{width}")
    if model.decode_head.hamburger.random_bases:
        raise ValueError("the model draws random NMF bases; set fixed ones (set_nmf_bases) before export")

    class LowRes(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.model = model

        def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
            return self.model.lowres_logits(rgb, depth)

    example = (torch.zeros(1, 3, height, width), torch.zeros(1, 3, height, width))
    return export_onnx(LowRes(), example, path, ["rgb", "depth"], ["logits"], opset=opset,
                       metadata={"egonav_model": "dformerv2", "variant": model.variant, "dataset": model.dataset,
                                 "height": height, "width": width})

