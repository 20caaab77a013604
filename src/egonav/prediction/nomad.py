"""NoMaD in plain torch with the released model's module names (no official package, no diffusers).

``NoMaD`` holds the three parts of the released ``nomad.yaml`` model: ``vision_encoder``, ``noise_pred_net``
(diffusion_policy's ``ConditionalUnet1D(input_dim=2, global_cond_dim=256, down_dims=[64, 128, 256])``) and
``dist_pred_net`` (256 → 64 → 16 → 1). :func:`sample_actions` is the deployment's DDPM sampling (10 steps,
squared-cosine betas, clipped x̂₀, the "fixed small" variance) and :func:`actions_from_deltas` its
``get_action`` (un-normalise, cumulative sum).

The vision encoder (``vision_encoder.*``, the official ``NoMaD_ViNT(obs_encoding_size=256, context_size=3, 4
heads, 4 layers, ff factor 4)`` with every BatchNorm replaced by ``GroupNorm(C // 16, C)``): an EfficientNet-B0
on each of the 4 frames and one on the current frame stacked with the goal, 1280 → 256 tokens (frames oldest
first, the frame + goal token last), the positional encoding, four pre-norm transformer layers and the mean
over the tokens. ``goal_mask`` per sample: 0 = the goal is used (navigation), 1 = masked (exploration): the
goal token is left out of attention and zeroed, and the mean over the others is rescaled by 5/4, so the
goal image has no effect.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from egonav.checkpoints import CheckpointError, load_state_dict_file, strict_load
from egonav.prediction.efficientnet import FEATURES, EfficientNetB0, group_norm
from egonav.prediction.vint import PositionalEncoding, pre_norm_encoder

__all__ = ["ACTION_MAX", "ACTION_MIN", "NOMAD_IMAGE_SIZE", "ConditionalUnet1D", "DdpmSchedule", "DenseNetwork", "NoMaD",
           "NoMaDParts", "NoMaDRunner", "NoMaDVisionEncoder", "actions_from_deltas", "ddpm_schedule", "ddpm_step",
           "load_nomad", "sample_actions", "shared_context", "torch_parts"]

NOMAD_IMAGE_SIZE = (96, 96)  # (width, height), as the official nomad.yaml
TRAJECTORY_LENGTH = 8  # nomad.yaml len_traj_pred
DEPLOYMENT_SAMPLES = 8  # navigate.py --num-samples

ACTION_MIN = np.array([-2.5, -4.0])  # the training data's action statistics (data_config.yaml: action_stats)
ACTION_MAX = np.array([5.0, 4.0])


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

    def frame_tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """(N, D) tokens of (N, 3, H, W) single frames."""
        return self.compress_obs_enc(self.obs_encoder.pooled(frames))

    def goal_token(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """(B, D) tokens of (B, 3, H, W) current frames stacked with their goals."""
        return self.compress_goal_enc(self.goal_encoder.pooled(torch.cat([current, goal], 1)))

    def tokens(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """(B, context + 2, D) tokens before the positional encoding."""
        batch = obs.shape[0]
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)  # frame-major, as ViNT
        obs_tokens = self.frame_tokens(frames).reshape(self.context_size + 1, batch, self.obs_encoding_size)
        goal_token = self.goal_token(obs[:, 3 * self.context_size:], goal)
        return torch.cat([obs_tokens.transpose(0, 1), goal_token.unsqueeze(1)], dim=1)

    def condition(self, tokens: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        """(B, D) conditioning of (B, context + 2, D) tokens and (B,) goal masks (0 = used, 1 = masked)."""
        mask = goal_mask.long()
        encoded = self.sa_encoder(self.positional_encoding(tokens), src_key_padding_mask=self._ignored[mask])
        return torch.mean(encoded * self._mean_weights[mask].unsqueeze(-1), dim=1)

    def forward(self, obs: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        """(B, D) conditioning of (B, 3·(context + 1), H, W) frames, (B, 3, H, W) goals and (B,) int64 masks."""
        return self.condition(self.tokens(obs, goal), goal_mask)


class _Conv1dBlock(nn.Module):
    """Conv1d (same length), GroupNorm, Mish; parameters under ``block.0`` and ``block.1``."""

    def __init__(self, inp: int, out: int, kernel: int, groups: int = 8) -> None:
        super().__init__()
        self.block = nn.Sequential(nn.Conv1d(inp, out, kernel, padding=kernel // 2), nn.GroupNorm(groups, out), nn.Mish())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class _ResidualBlock(nn.Module):
    """Two conv blocks with the condition added between them (FiLM bias, no scale) and a residual path
    (a 1×1 convolution where the width changes)."""

    def __init__(self, inp: int, out: int, cond_dim: int, kernel: int = 3, groups: int = 8) -> None:
        super().__init__()
        self.blocks = nn.ModuleList([_Conv1dBlock(inp, out, kernel, groups), _Conv1dBlock(out, out, kernel, groups)])
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, out), nn.Unflatten(-1, (out, 1)))
        self.residual_conv = nn.Conv1d(inp, out, 1) if inp != out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.blocks[1](self.blocks[0](x) + self.cond_encoder(cond))
        return out + self.residual_conv(x)


class _Resample(nn.Module):
    """Halving (Conv1d k3 s2 p1) or doubling (ConvTranspose1d k4 s2 p1) the length; parameters under ``conv``."""

    def __init__(self, dim: int, up: bool) -> None:
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1) if up else nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class _StepEmbedding(nn.Module):
    """Sinusoidal embedding of the diffusion step: [sin | cos] of t·exp(−ln 10⁴·i / (D/2 − 1))."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freqs = torch.exp(torch.arange(half, device=t.device) * -(math.log(10000) / (half - 1)))
        angles = t[:, None] * freqs[None, :]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ConditionalUnet1D(nn.Module):
    """The noise-prediction U-Net over an action sequence (B, horizon, input_dim), conditioned on the step and
    a global vector; module names as diffusion_policy's (registration order: mid, step encoder, up, down, final)."""

    def __init__(self, input_dim: int = 2, global_cond_dim: int = 256, diffusion_step_embed_dim: int = 256,
                 down_dims: tuple[int, ...] = (64, 128, 256), kernel_size: int = 3, n_groups: int = 8) -> None:
        super().__init__()
        dims = (input_dim, *down_dims)
        stages = list(zip(dims[:-1], dims[1:]))
        cond = diffusion_step_embed_dim + global_cond_dim
        block = lambda a, b: _ResidualBlock(a, b, cond, kernel_size, n_groups)  # noqa: E731
        self.mid_modules = nn.ModuleList([block(dims[-1], dims[-1]), block(dims[-1], dims[-1])])
        embed = diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(_StepEmbedding(embed), nn.Linear(embed, 4 * embed), nn.Mish(),
                                                    nn.Linear(4 * embed, embed))
        self.up_modules = nn.ModuleList(
            nn.ModuleList([block(2 * out, inp), block(inp, inp), _Resample(inp, up=True)])
            for inp, out in reversed(stages[1:]))
        self.down_modules = nn.ModuleList(
            nn.ModuleList([block(inp, out), block(out, out), _Resample(out, up=False) if k < len(stages) - 1
                           else nn.Identity()]) for k, (inp, out) in enumerate(stages))
        self.final_conv = nn.Sequential(_Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
                                        nn.Conv1d(down_dims[0], input_dim, 1))

    def forward(self, sample: torch.Tensor, timestep: int | torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        """The predicted noise of ``sample`` (B, horizon, input_dim) at ``timestep`` (an int, a 0-d or (B,) tensor)."""
        t = torch.as_tensor(timestep, dtype=torch.long, device=sample.device).reshape(-1).expand(sample.shape[0])
        cond = torch.cat([self.diffusion_step_encoder(t), global_cond], dim=-1)
        x, skips = sample.transpose(1, 2), []
        for first, second, resample in self.down_modules:
            x = second(first(x, cond), cond)
            skips.append(x)
            x = resample(x)
        for block in self.mid_modules:
            x = block(x, cond)
        for first, second, resample in self.up_modules:
            x = resample(second(first(torch.cat([x, skips.pop()], dim=1), cond), cond))
        return self.final_conv(x).transpose(1, 2)


class DenseNetwork(nn.Module):
    """NoMaD's temporal-distance head on the conditioning: D → D/4 → D/16 → 1 with ReLUs."""

    def __init__(self, embedding_dim: int = 256) -> None:
        super().__init__()
        self.embedding_dim = embedding_dim
        self.network = nn.Sequential(nn.Linear(embedding_dim, embedding_dim // 4), nn.ReLU(),
                                     nn.Linear(embedding_dim // 4, embedding_dim // 16), nn.ReLU(),
                                     nn.Linear(embedding_dim // 16, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x.reshape(-1, self.embedding_dim))


class NoMaD(nn.Module):
    """The released NoMaD: vision encoder, noise-prediction U-Net, distance head."""

    def __init__(self, context_size: int = 3, encoding_size: int = 256, down_dims: tuple[int, ...] = (64, 128, 256),
                 attention_layers: int = 4) -> None:
        super().__init__()
        self.vision_encoder = NoMaDVisionEncoder(context_size, encoding_size, mha_num_attention_layers=attention_layers)
        self.noise_pred_net = ConditionalUnet1D(2, encoding_size, down_dims=tuple(down_dims))
        self.dist_pred_net = DenseNetwork(encoding_size)


@dataclass(frozen=True)
class DdpmSchedule:
    """The DDPM constants: ``timesteps`` (the inference steps, last first), float32 ``betas`` and ``alphas_cumprod``."""

    timesteps: np.ndarray
    betas: np.ndarray
    alphas_cumprod: np.ndarray


def ddpm_schedule(train_steps: int = 10, inference_steps: int = 10, max_beta: float = 0.999) -> DdpmSchedule:
    """The squared-cosine ("squaredcos_cap_v2") schedule: β_i = min(1 − ᾱ(i+1)/ᾱ(i), 0.999) with
    ᾱ(t) = cos²((t/T + 0.008)/1.008 · π/2), in float64 then float32; timesteps spaced evenly ("leading")."""
    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = np.array([min(1 - alpha_bar((i + 1) / train_steps) / alpha_bar(i / train_steps), max_beta)
                      for i in range(train_steps)], dtype=np.float32)
    alphas_cumprod = np.cumprod(1.0 - betas, dtype=np.float32)
    ratio = train_steps // inference_steps
    timesteps = (np.arange(inference_steps) * ratio)[::-1].astype(np.int64)
    return DdpmSchedule(timesteps, betas, alphas_cumprod)


def ddpm_step(noise: np.ndarray, t: int, x: np.ndarray, schedule: DdpmSchedule,
              variance_noise: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """One reverse step from ``x`` at step ``t`` given the predicted ``noise``: (x at the previous step, the
    clipped x̂₀). Float32, as the deployment's scheduler ("epsilon" prediction, clipped to [−1, 1])."""
    step = len(schedule.alphas_cumprod) // len(schedule.timesteps)
    abar = schedule.alphas_cumprod[t]
    abar_prev = schedule.alphas_cumprod[t - step] if t - step >= 0 else np.float32(1.0)
    alpha, beta = abar / abar_prev, np.float32(1.0) - abar / abar_prev
    x, noise = np.asarray(x, dtype=np.float32), np.asarray(noise, dtype=np.float32)
    x0 = np.clip((x - np.sqrt(1 - abar) * noise) / np.sqrt(abar), -1.0, 1.0)
    mean = (np.sqrt(abar_prev) * beta / (1 - abar)) * x0 + (np.sqrt(alpha) * (1 - abar_prev) / (1 - abar)) * x
    if t > 0 and variance_noise is not None:
        variance = max((1 - abar_prev) / (1 - abar) * beta, np.float32(1e-20))
        mean = mean + np.sqrt(variance) * np.asarray(variance_noise, dtype=np.float32)
    return mean.astype(np.float32), x0.astype(np.float32)


def sample_actions(predict_noise: Callable[[np.ndarray, int], np.ndarray], initial: np.ndarray, schedule: DdpmSchedule,
                   variance_noise: np.ndarray | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
    """Normalised action deltas (S, horizon, 2) by DDPM from ``initial`` noise; ``predict_noise(x, t)`` is the
    conditioned noise network at step ``t``.

    ``variance_noise`` (steps − 1, S, horizon, 2): the noise added after each step but the last (drawn from
    ``rng`` when None)."""
    x = np.asarray(initial, dtype=np.float32)
    for i, t in enumerate(schedule.timesteps):
        z = None
        if t > 0:
            z = variance_noise[i] if variance_noise is not None else rng.standard_normal(x.shape, dtype=np.float32)
        x, _ = ddpm_step(predict_noise(x, int(t)), int(t), x, schedule, z)
    return x


def actions_from_deltas(deltas: np.ndarray) -> np.ndarray:
    """Normalised deltas (…, 2) in [−1, 1] → waypoints: un-normalised with the training data's action range
    (float64), cumulatively summed over the horizon; float32 (the deployment's ``get_action``)."""
    d = np.asarray(deltas, dtype=np.float64).reshape(len(deltas), -1, 2)
    return np.cumsum((d + 1) / 2 * (ACTION_MAX - ACTION_MIN) + ACTION_MIN, axis=1).astype(np.float32)


def load_nomad(path: str | Path) -> NoMaD:
    """Load a NoMaD checkpoint strictly: the released file is a plain state_dict (``module.`` prefixes of
    DataParallel training stripped); the configuration (context size, encoding size, attention layers, the
    U-Net's widths) is read from the tensors' shapes; every missing, unexpected or mis-shaped key is named."""
    state = {k.removeprefix("module."): v for k, v in load_state_dict_file(path).items()}
    try:
        tokens = state["vision_encoder.positional_encoding.pos_enc"].shape[1]
        encoding = state["vision_encoder.compress_obs_enc.weight"].shape[0]
        stages = len({k.split(".")[2] for k in state if k.startswith("noise_pred_net.down_modules.")})
        down_dims = tuple(state[f"noise_pred_net.down_modules.{k}.0.blocks.0.block.0.weight"].shape[0]
                          for k in range(stages))
        layers = len({k.split(".")[3] for k in state if k.startswith("vision_encoder.sa_encoder.layers.")})
    except (KeyError, IndexError) as err:
        raise CheckpointError(f"{path}: not a NoMaD checkpoint (no key {err})") from None
    model = NoMaD(context_size=tokens - 2, encoding_size=encoding, down_dims=down_dims, attention_layers=layers)
    strict_load(model, state, f"NoMaD(context {tokens - 2}, encoding {encoding}, {layers} layers, U-Net {list(down_dims)})")
    return model.eval()


@dataclass(frozen=True)
class NoMaDParts:
    """NoMaD's three networks as array functions (torch or onnxruntime): ``encode(obs, goal, goal_mask)`` → (B, D)
    conditioning of B goals (a single context (1, …) is shared by all of them), ``predict_noise(x, t, cond)``
    with (B, horizon, 2) samples and (B,) int64 steps → noise, ``distance(cond)`` → (B, 1); ``context_size``: the
    past frames the encoder takes besides the current one; ``reset()``: forget what earlier frames left behind."""

    encode: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    predict_noise: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    distance: Callable[[np.ndarray], np.ndarray]
    context_size: int
    reset: Callable[[], None] = lambda: None


def shared_context(encode: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]):
    """``encode`` of a network that takes one context per goal, accepting a single context for all goals."""
    def broadcasting(obs: np.ndarray, goal: np.ndarray, goal_mask: np.ndarray) -> np.ndarray:
        return encode(np.repeat(obs, len(goal), axis=0) if len(obs) == 1 else obs, goal, goal_mask)
    return broadcasting


def torch_parts(model: NoMaD) -> NoMaDParts:
    """The parts of a torch NoMaD (eval mode, no gradient; the process's thread count applied)."""
    from egonav.runtime import apply_torch_threads, torch_function

    apply_torch_threads()
    model = model.eval()
    return NoMaDParts(shared_context(torch_function(model.vision_encoder)), torch_function(model.noise_pred_net),
                      torch_function(model.dist_pred_net), model.vision_encoder.context_size)


class NoMaDRunner:
    """NoMaD as a predictor's network: (obs, goal) → (distance, waypoints (1, 8, 2)).

    Navigation mode (``explore=False``, the default): the goal is used (mask 0). Exploration mode (the
    deployment's explore.py): the goal is masked (mask 1) and replaced by Gaussian noise, so the samples follow
    the context alone. ``samples`` action sequences are drawn by DDPM from a generator seeded with ``seed`` at
    every :meth:`reset` (the deployment draws unseeded noise; a seed makes episodes repeatable) and the first
    is taken, un-normalised and summed as the deployment does."""

    def __init__(self, parts: NoMaDParts, samples: int = DEPLOYMENT_SAMPLES, seed: int = 0, explore: bool = False) -> None:
        self.parts, self.samples, self.seed, self.explore = parts, samples, seed, explore
        self.schedule = ddpm_schedule()
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.parts.reset()

    def distances(self, obs: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """(B,) temporal distances from one context (1, 12, 96, 96) to B goals (B, 3, 96, 96), goals used."""
        cond = self.parts.encode(obs, goals, np.zeros(goals.shape[0], dtype=np.int64))
        return self.parts.distance(cond).ravel()

    def __call__(self, obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.explore:
            goal = self.rng.standard_normal(goal.shape, dtype=np.float32)
        cond = self.parts.encode(obs, goal, np.full(1, int(self.explore), dtype=np.int64))
        dist = self.parts.distance(cond)
        conds = np.repeat(cond, self.samples, axis=0)
        steps = np.empty(self.samples, dtype=np.int64)

        def predict_noise(x: np.ndarray, t: int) -> np.ndarray:
            steps.fill(t)
            return self.parts.predict_noise(x, steps, conds)

        initial = self.rng.standard_normal((self.samples, TRAJECTORY_LENGTH, 2), dtype=np.float32)
        deltas = sample_actions(predict_noise, initial, self.schedule, rng=self.rng)
        return dist, actions_from_deltas(deltas)[:1]
