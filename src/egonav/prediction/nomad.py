"""NoMaD in plain torch with the released model's module names (issue #25: the vision encoder so far).

The vision encoder (``vision_encoder.*``, the official ``NoMaD_ViNT(obs_encoding_size=256, context_size=3, 4
heads, 4 layers, ff factor 4)`` with every BatchNorm replaced by ``GroupNorm(C // 16, C)``): an EfficientNet-B0
on each of the 4 frames and one on the current frame stacked with the goal, 1280 → 256 tokens (frames oldest
first, the frame + goal token last), the positional encoding, four pre-norm transformer layers and the mean
over the tokens. ``goal_mask`` per sample: 0 = the goal is used (navigation), 1 = masked (exploration): the
goal token is left out of attention and zeroed, and the mean over the others is rescaled by 5/4, so the
goal image has no effect.
"""

from __future__ import annotations

import torch
from torch import nn

from egonav.prediction.efficientnet import FEATURES, EfficientNetB0, group_norm
from egonav.prediction.vint import PositionalEncoding, pre_norm_encoder

__all__ = ["NoMaDVisionEncoder"]


class NoMaDVisionEncoder(nn.Module):
    """NoMaD's observation-and-goal encoder; the defaults are the released ``nomad.yaml`` configuration."""

    def __init__(self, context_size: int = 3, obs_encoding_size: int = 256, mha_num_attention_heads: int = 4,
                 mha_num_attention_layers: int = 4, mha_ff_dim_factor: int = 4) -> None:
        super().__init__()
        self.context_size, self.obs_encoding_size = context_size, obs_encoding_size
        self.obs_encoder = EfficientNetB0(3, norm=group_norm)
        self.goal_encoder = EfficientNetB0(6, norm=group_norm)
        self.compress_obs_enc = nn.Linear(FEATURES, obs_encoding_size)
        self.compress_goal_enc = nn.Linear(FEATURES, obs_encoding_size)
        self.positional_encoding = PositionalEncoding(obs_encoding_size, context_size + 2)
        self.sa_layer, self.sa_encoder = pre_norm_encoder(obs_encoding_size, mha_num_attention_heads,
                                                          mha_ff_dim_factor * obs_encoding_size, mha_num_attention_layers)
        tokens = context_size + 2
        # per mask value (0: goal used, 1: masked): which tokens attention ignores, and the weights of the mean
        self.register_buffer("_ignored", torch.tensor([[False] * tokens, [False] * (tokens - 1) + [True]]),
                             persistent=False)
        self.register_buffer("_mean_weights", torch.tensor([[1.0] * tokens, [tokens / (tokens - 1)] * (tokens - 1) + [0.0]]),
                             persistent=False)

    def tokens(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """(B, context + 2, D) tokens before the positional encoding."""
        batch = obs.shape[0]
        goal_token = self.compress_goal_enc(self.goal_encoder.pooled(torch.cat([obs[:, 3 * self.context_size:], goal], 1)))
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)  # frame-major, as ViNT
        obs_tokens = self.compress_obs_enc(self.obs_encoder.pooled(frames))
        obs_tokens = obs_tokens.reshape(self.context_size + 1, batch, self.obs_encoding_size).transpose(0, 1)
        return torch.cat([obs_tokens, goal_token.unsqueeze(1)], dim=1)

    def forward(self, obs: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        """(B, D) conditioning of (B, 3·(context + 1), H, W) frames, (B, 3, H, W) goals and (B,) int64 masks."""
        mask = goal_mask.long()
        encoded = self.sa_encoder(self.positional_encoding(self.tokens(obs, goal)),
                                  src_key_padding_mask=self._ignored[mask])
        return torch.mean(encoded * self._mean_weights[mask].unsqueeze(-1), dim=1)
