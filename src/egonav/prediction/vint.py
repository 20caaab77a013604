"""ViNT in plain torch with the released model's module names (no official package, no efficientnet_pytorch).

Architecture (``ViNT(context_size=5, len_traj_pred=5, learn_angle=True, obs_encoding_size=512, …)`` as the
official ``vint.yaml`` builds it): an EfficientNet-B0 on each of the context + 1 frames (``obs_encoder``) and one
with a 6-channel stem on the current frame stacked with the goal (``goal_encoder``; late fusion: the goal
alone), pooled and compressed to 512-d tokens (frames oldest first, the goal last), a fixed sinusoidal
positional encoding (a saved buffer), four pre-norm transformer encoder layers (4 heads, feed-forward
2048, exact GELU), the flattened tokens through five Linear + ReLU layers to 32-d, a temporal-distance head
and a 5-waypoint action head (x, y cumulatively summed; cos, sin normalised). Units are normalised, as GNM's.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional as F

from egonav.checkpoints import CheckpointError, load_state_dict_file, strict_load
from egonav.prediction.efficientnet import FEATURES, EfficientNetB0
from egonav.prediction.gnm import waypoint_actions

__all__ = ["MultiLayerDecoder", "PositionalEncoding", "ViNT", "load_vint", "pre_norm_encoder"]

VINT_IMAGE_SIZE = (85, 64)  # (width, height), as the official vint.yaml


class PositionalEncoding(nn.Module):
    """Sinusoidal encoding added to the tokens: ``pos_enc[0, p, 2i] = sin(p·d_i)``, ``[…, 2i+1] = cos(p·d_i)``,
    ``d_i = exp(−2i·ln 10⁴ / D)``, computed in float32 and saved with the model (a checkpoint's value wins)."""

    def __init__(self, d_model: int, max_seq_len: int) -> None:
        super().__init__()
        position = torch.arange(max_seq_len, dtype=torch.float32).unsqueeze(1)
        div_term = torch.exp(torch.arange(0, d_model, 2, dtype=torch.float32) * (-math.log(10000.0) / d_model))
        pos_enc = torch.zeros(max_seq_len, d_model)
        pos_enc[:, 0::2] = torch.sin(position * div_term)
        pos_enc[:, 1::2] = torch.cos(position * div_term)
        self.register_buffer("pos_enc", pos_enc.unsqueeze(0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.pos_enc[:, : x.size(1)]


def pre_norm_encoder(dim: int, heads: int, ff_dim: int, layers: int) -> tuple[nn.Module, nn.Module]:
    """(the template layer, the encoder of ``layers`` copies of it): pre-norm, exact GELU, batch first, dropout
    0.1 (off in eval), as ViNT and NoMaD build them (the template is in their checkpoints, unused)."""
    template = nn.TransformerEncoderLayer(dim, heads, ff_dim, activation="gelu", batch_first=True, norm_first=True)
    return template, nn.TransformerEncoder(template, layers, enable_nested_tensor=False)


class MultiLayerDecoder(nn.Module):
    """Positional encoding, a pre-norm transformer encoder and an MLP over the flattened tokens (ReLU after
    every Linear, the last included). ``sa_layer`` is the template the encoder's layers were copied from: it
    is in the checkpoints and unused."""

    def __init__(self, embed_dim: int = 512, seq_len: int = 6, output_layers: tuple[int, ...] = (256, 128, 64, 32),
                 nhead: int = 8, num_layers: int = 8, ff_dim_factor: int = 4) -> None:
        super().__init__()
        self.positional_encoding = PositionalEncoding(embed_dim, seq_len)
        self.sa_layer, self.sa_decoder = pre_norm_encoder(embed_dim, nhead, ff_dim_factor * embed_dim, num_layers)
        sizes = (seq_len * embed_dim, embed_dim, *output_layers)
        self.output_layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        x = self.sa_decoder(self.positional_encoding(tokens)).reshape(tokens.shape[0], -1)
        for layer in self.output_layers:
            x = F.relu(layer(x))
        return x


class ViNT(nn.Module):
    """The ViNT network; the defaults are the released ``vint.yaml`` configuration."""

    def __init__(self, context_size: int = 5, len_traj_pred: int = 5, learn_angle: bool = True,
                 obs_encoding_size: int = 512, late_fusion: bool = False, mha_num_attention_heads: int = 4,
                 mha_num_attention_layers: int = 4, mha_ff_dim_factor: int = 4) -> None:
        super().__init__()
        self.context_size, self.len_trajectory_pred, self.learn_angle = context_size, len_traj_pred, learn_angle
        self.late_fusion, self.obs_encoding_size = late_fusion, obs_encoding_size
        self.num_action_params = 4 if learn_angle else 2
        self.obs_encoder = EfficientNetB0(3)
        self.goal_encoder = EfficientNetB0(3 if late_fusion else 6)
        self.compress_obs_enc = nn.Linear(FEATURES, obs_encoding_size)
        self.compress_goal_enc = nn.Linear(FEATURES, obs_encoding_size)
        self.decoder = MultiLayerDecoder(obs_encoding_size, context_size + 2, (256, 128, 64, 32),
                                         mha_num_attention_heads, mha_num_attention_layers, mha_ff_dim_factor)
        self.dist_predictor = nn.Sequential(nn.Linear(32, 1))
        self.action_predictor = nn.Sequential(nn.Linear(32, len_traj_pred * self.num_action_params))

    def frame_tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """(N, D) tokens of (N, 3, H, W) single frames (the observation encoder and its compression)."""
        return self.compress_obs_enc(self.obs_encoder.pooled(frames))

    def goal_token(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """(B, D) goal tokens of (B, 3, H, W) current frames and goals (late fusion: the goal alone)."""
        goal_input = goal if self.late_fusion else torch.cat([current, goal], dim=1)
        return self.compress_goal_enc(self.goal_encoder.pooled(goal_input))

    def tokens(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """(B, context + 2, D) tokens of (B, 3·(context + 1), H, W) frames (oldest first) and (B, 3, H, W) goals."""
        batch = obs.shape[0]
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)  # frame-major: all batches' oldest frames first
        obs_tokens = self.frame_tokens(frames).reshape(self.context_size + 1, batch, self.obs_encoding_size)
        goal_token = self.goal_token(obs[:, 3 * self.context_size:], goal)
        return torch.cat([obs_tokens.transpose(0, 1), goal_token.unsqueeze(1)], dim=1)

    def outputs(self, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(distance (B, 1), actions (B, len_traj_pred, 4 or 2)) of (B, context + 2, D) tokens, normalised units."""
        final = self.decoder(tokens)
        return self.dist_predictor(final), waypoint_actions(self.action_predictor(final), self.len_trajectory_pred,
                                                            self.learn_angle)

    def forward(self, obs: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(distance (B, 1), actions (B, len_traj_pred, 4 or 2)) in normalised units."""
        return self.outputs(self.tokens(obs, goal))


def load_vint(path: str | Path) -> ViNT:
    """Load a ViNT checkpoint strictly: the official file (the whole model pickled under ``model``, read
    without the official classes or efficientnet_pytorch, DataParallel unwrapped) or a plain state_dict. The
    configuration (context size, late fusion, trajectory length, angles, encoding size) is read from the
    tensors' shapes; every missing, unexpected or mis-shaped key is named."""
    state = {k.removeprefix("module."): v for k, v in load_state_dict_file(path).items()}
    try:
        seq_len = state["decoder.positional_encoding.pos_enc"].shape[1]
        goal_channels = state["goal_encoder._conv_stem.weight"].shape[1]
        action_out = state["action_predictor.0.weight"].shape[0]
        encoding = state["compress_obs_enc.weight"].shape[0]
        heads_ff = state["decoder.sa_decoder.layers.0.linear1.weight"].shape[0] // encoding
        layers = len({k.split(".")[3] for k in state if k.startswith("decoder.sa_decoder.layers.")})
    except (KeyError, IndexError) as err:
        raise CheckpointError(f"{path}: not a ViNT checkpoint (no key {err})") from None
    late_fusion = goal_channels == 3
    learn_angle = action_out % 4 == 0
    model = ViNT(context_size=seq_len - 2, len_traj_pred=action_out // (4 if learn_angle else 2), learn_angle=learn_angle,
                 obs_encoding_size=encoding, late_fusion=late_fusion, mha_num_attention_layers=layers,
                 mha_ff_dim_factor=heads_ff)
    strict_load(model, state, f"ViNT(context {seq_len - 2}{', late fusion' if late_fusion else ''}, {action_out} action outputs)")
    return model.eval()
