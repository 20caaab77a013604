"""Training ViNT and NoMaD on trajectories in the official layout (``egonav dataset export``), in plain torch.

Samples, labels and losses follow the official recipe (``vint_train``; docs/prediction.md gives the sources):

* **ViNT**: the GNM recipe (:mod:`egonav.prediction.training`): a context of 5 past 4 Hz frames and the
  current one, goals 1 … 20 frames ahead or (1 in 21) a frame of another trajectory (distance label 20), the
  next 5 positions over the waypoint spacing with (cos, sin) of the relative yaw, action mask 2 < d < 10 and
  not a negative, loss α·1e-2·MSE(distance) + (1 − α)·masked MSE(actions) with α = 0.5; AdamW, lr 5e-4.
* **NoMaD**: a context of 3, 96×96 frames, the same goal sampling, the next 8 positions (no angles) as
  per-step deltas normalised to [−1, 1] with the action range [−2.5, −4] … [5, 4], action mask 3 < d < 20 and
  not a negative; per sample the goal is masked with probability 0.5; the distance head on the conditioning
  (MSE over the samples whose goal is used), the noise-prediction loss of DDPM (a step t uniform in 0 … 9, the
  sample noised with the squared-cosine schedule, MSE of the predicted noise, masked by the action mask); loss
  α·distance + (1 − α)·diffusion with α = 1e-4; AdamW, lr 1e-4; an exponential moving average of the weights
  (diffusers' EMAModel schedule, power 0.75) is what the checkpoint's ``model`` holds and what inference loads.

Batches of consecutive frames (how this trainer differs in execution, not in what it computes): a batch is
``batch // run`` runs of ``run`` consecutive samples of one trajectory (runs cut at a random offset, shuffled
every epoch), and each frame of a run's context window goes through the observation encoder once, however
many of the run's samples see it. A run of 8 ViNT samples needs 13 encoder passes instead of 48, so a batch
takes a third of the time on a CPU; every sample's inputs, labels and loss are the official ones. The
augmentation (as gnm-sim's: a mirror with probability 0.5, gain 0.7–1.3, offset ±20 grey levels) is drawn
once per run. Further deviations, for a CPU budget of a few epochs where the official models train for
tens of epochs on GPUs: EfficientNet's drop-connect and feature dropout are not applied (both are inactive at
inference); the rate rises linearly over the first ``warmup_steps`` steps and then stays constant (the
official cosine schedule assumes 100 epochs); ViNT's BatchNorm statistics are re-estimated after every epoch
as gnm-sim's are. Each epoch's draws are seeded from (seed, epoch), so a resumed run draws what an
uninterrupted one would; the checkpoint is rewritten atomically after every epoch.
"""

from __future__ import annotations

import copy
import itertools
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from egonav.files import atomic_path
from egonav.prediction.gnm import IMAGE_SIZE, normalise_frames
from egonav.prediction.sim_networks import build_network
from egonav.prediction.training import (
    BN_CALIBRATION_BATCHES,
    TrainConfig,
    TrajectoryDataset,
    augmented,
    gnm_loss,
    learning_rate,
    recalibrate_batch_norm,
)

__all__ = ["SIM_ARCHITECTURES", "ExponentialMovingAverage", "FrameBatch",
           "NetworkTrainConfig", "frame_batches", "nomad_loss", "normalised_deltas", "train_network", "vint_loss"]

NOMAD_ACTION_RANGE = (3, 20)  # nomad.yaml action min/max_dist_cat
GOAL_MASK_PROBABILITY = 0.5  # nomad.yaml goal_mask_prob
NOMAD_ALPHA = 1e-4  # nomad.yaml alpha
PROGRESS_EVERY = 50  # batches between progress lines
# the shipped models' sizes (the official classes with smaller settings; docs/prediction.md)
SIM_ARCHITECTURES = {"vint": {"obs_encoding_size": 256, "mha_num_attention_layers": 2},
                     "nomad": {"encoding_size": 256, "attention_layers": 2, "down_dims": (32, 64, 128)}}


@dataclass(frozen=True)
class NetworkTrainConfig:
    """A ViNT or NoMaD training run; ``architecture``: constructor arguments of the network (empty: the
    released configuration)."""

    model: str = "vint"  # "vint" or "nomad"
    epochs: int = 2
    batch: int = 64
    run: int = 8
    lr: float | None = None  # None: the official rate of the model (ViNT 5e-4, NoMaD 1e-4)
    seed: int = 0
    device: str = "cpu"
    warmup_steps: int = 300
    architecture: dict = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.lr if self.lr is not None else {"vint": 5e-4, "nomad": 1e-4}[self.model]


@dataclass(frozen=True)
class FrameBatch:
    """Samples whose context frames are stored once: ``frames`` (U, 3, H, W) normalised, ``context`` (B, C + 1)
    indices into them (oldest first, the current frame last), ``goals`` (B, 3, H, W), ``distance`` (B,) in
    frames, ``actions`` (B, len, 4 or 2) in waypoint spacings, ``mask`` (B,) where the actions are trained."""

    frames: torch.Tensor
    context: torch.Tensor
    goals: torch.Tensor
    distance: torch.Tensor
    actions: torch.Tensor
    mask: torch.Tensor

    def to(self, device: str) -> FrameBatch:
        images = {"memory_format": torch.channels_last}
        return FrameBatch(self.frames.to(device, **images), self.context.to(device), self.goals.to(device, **images),
                          self.distance.to(device), self.actions.to(device), self.mask.to(device))


def _runs(dataset: TrajectoryDataset, run: int) -> list[tuple[int, int, int]]:
    """(trajectory, first sample frame, samples) of every run of up to ``run`` consecutive samples, cut at a
    random offset per trajectory."""
    runs = []
    for t, (_, pos, _) in enumerate(dataset.trajectories):
        first, end = dataset.context_size, len(pos) - dataset.len_traj_pred
        if end <= first:
            continue
        bounds = sorted({first, *range(first + int(dataset.rng.integers(run)), end, run), end})
        runs += [(t, a, b - a) for a, b in zip(bounds, bounds[1:])]
    return runs


def frame_batches(dataset: TrajectoryDataset, batch: int, run: int) -> Iterator[FrameBatch]:
    """One epoch of batches of ``batch // run`` shuffled runs (all draws from ``dataset.rng``)."""
    runs = _runs(dataset, run)
    order = dataset.rng.permutation(len(runs))
    per_batch = max(1, batch // run)
    for k in range(0, len(order), per_batch):
        frames, context, goals, distance, actions, mask = [], [], [], [], [], []
        stored = 0
        for r in order[k:k + per_batch]:
            t, first, count = runs[r]
            window = list(dataset.trajectories[t][0][first - dataset.context_size:first + count])
            drawn = [dataset.draw_goal(t, i) for i in range(first, first + count)]
            labels = np.stack([dataset.labels(t, i) for i in range(first, first + count)])
            images = window + [goal for goal, _, _ in drawn]
            if dataset.augment:
                images, labels = augmented(images, labels, *dataset.draw_augmentation())
            frames += images[:len(window)]
            goals += images[len(window):]
            context += [stored + j + np.arange(dataset.context_size + 1) for j in range(count)]
            stored += len(window)
            distance += [d for _, d, _ in drawn]
            actions.append(labels)
            mask += [dataset.action_mask(d, negative) for _, d, negative in drawn]
        yield FrameBatch(torch.from_numpy(_chunked(frames)), torch.from_numpy(np.stack(context)),
                         torch.from_numpy(_chunked(goals)), torch.tensor(distance, dtype=torch.float32),
                         torch.from_numpy(np.concatenate(actions)), torch.tensor(mask, dtype=torch.float32))


def _chunked(images: list[np.ndarray]) -> np.ndarray:
    """(N, 3, H, W) ImageNet-normalised frames of N (H, W, 3) images in 0…255."""
    stacked = normalise_frames(images)[0]
    return stacked.reshape(len(images), 3, *stacked.shape[1:])


def _tokens(model, batch: FrameBatch) -> torch.Tensor:
    """(B, C + 2, D) tokens of a batch: each stored frame encoded once, then gathered per sample."""
    frame_tokens = model.frame_tokens(batch.frames)[batch.context]
    goal_token = model.goal_token(batch.frames[batch.context[:, -1]], batch.goals)
    return torch.cat([frame_tokens, goal_token.unsqueeze(1)], dim=1)


def vint_loss(model, batch: FrameBatch, generator: torch.Generator | None = None) -> torch.Tensor:
    """ViNT's (and GNM's) loss on a batch (``generator`` is unused: the loss draws nothing)."""
    dist, actions = model.outputs(_tokens(model, batch))
    return gnm_loss(dist, actions, batch.distance.unsqueeze(1), batch.actions, batch.mask)


def normalised_deltas(actions: torch.Tensor) -> torch.Tensor:
    """Waypoints (B, len, 2) in spacings → per-step deltas (the first from the origin) scaled to [−1, 1] by the
    action range [−2.5, −4] … [5, 4] (the official ``get_delta`` and ``normalize_data``)."""
    from egonav.prediction.nomad import ACTION_MAX, ACTION_MIN

    deltas = torch.diff(actions, dim=1, prepend=torch.zeros_like(actions[:, :1]))
    low = torch.as_tensor(ACTION_MIN, dtype=actions.dtype, device=actions.device)
    high = torch.as_tensor(ACTION_MAX, dtype=actions.dtype, device=actions.device)
    return (deltas - low) / (high - low) * 2 - 1


def _masked_mean(per_sample: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The official masked reduction: mean(loss · mask) / (mean(mask) + 1e-2)."""
    return (per_sample * mask).mean() / (mask.mean() + 1e-2)


def nomad_loss(model, batch: FrameBatch, generator: torch.Generator) -> torch.Tensor:
    """NoMaD's loss on a batch: goal masks, diffusion steps and noise drawn from ``generator``."""
    from egonav.prediction.nomad import ddpm_schedule

    size = batch.context.shape[0]
    goal_mask = (torch.rand(size, generator=generator) < GOAL_MASK_PROBABILITY).long().to(batch.mask.device)
    cond = model.vision_encoder.condition(_tokens(model.vision_encoder, batch), goal_mask)
    goal_used = 1.0 - goal_mask.float()
    dist_loss = _masked_mean((model.dist_pred_net(cond).squeeze(-1) - batch.distance) ** 2, goal_used)
    clean = normalised_deltas(batch.actions)
    schedule = ddpm_schedule()
    steps = torch.randint(0, len(schedule.alphas_cumprod), (size,), generator=generator)
    noise = torch.randn(clean.shape, generator=generator).to(clean.device)
    abar = torch.as_tensor(schedule.alphas_cumprod, device=clean.device)[steps.to(clean.device)].view(-1, 1, 1)
    noisy = abar.sqrt() * clean + (1 - abar).sqrt() * noise
    predicted = model.noise_pred_net(noisy, steps.to(clean.device), cond)
    diffusion_loss = _masked_mean(((predicted - noise) ** 2).mean(dim=(1, 2)), batch.mask)
    return NOMAD_ALPHA * dist_loss + (1 - NOMAD_ALPHA) * diffusion_loss


class ExponentialMovingAverage:
    """A copy of a model whose weights follow the trained ones with diffusers' EMAModel schedule: at the k-th
    update (k from 0) decay = min(0.9999, 1 − (1 + k)^−0.75), 0 at the first (a plain copy)."""

    def __init__(self, model: torch.nn.Module, updates: int = 0) -> None:
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.updates = updates

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        decay = 0.0 if self.updates == 0 else min(0.9999, 1.0 - (1.0 + self.updates) ** -0.75)
        for average, current in zip(self.model.state_dict().values(), model.state_dict().values()):
            if average.is_floating_point():
                average.mul_(decay).add_(current.detach(), alpha=1.0 - decay)
            else:
                average.copy_(current)
        self.updates += 1


def _dataset(data_dir: Path, model, config: NetworkTrainConfig) -> TrajectoryDataset:
    if config.model == "vint":
        return TrajectoryDataset(data_dir, model.context_size, model.len_trajectory_pred, config.seed, augment=True,
                                 image_size=IMAGE_SIZE, learn_angle=model.learn_angle)
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, TRAJECTORY_LENGTH

    return TrajectoryDataset(data_dir, model.vision_encoder.context_size, TRAJECTORY_LENGTH, config.seed, augment=True,
                             image_size=NOMAD_IMAGE_SIZE, learn_angle=False, action_range=NOMAD_ACTION_RANGE)


def _seed_epoch(dataset: TrajectoryDataset, generator: torch.Generator, seed: int, epoch: int) -> None:
    """Seed every draw of ``epoch`` from (seed, epoch): the dataset's, the loss's ``generator`` and torch's global
    one (the transformer's dropout)."""
    sequence = np.random.SeedSequence([seed, epoch])
    dataset.rng = np.random.default_rng(sequence)
    loss_seed, dropout_seed = sequence.generate_state(2, np.uint64)
    generator.manual_seed(int(loss_seed))
    torch.manual_seed(int(dropout_seed))


def train_network(data_dir: Path, out: Path, config: NetworkTrainConfig, log: Callable[[str], None] = print) -> Path:
    """Train (or resume training of) a ViNT or NoMaD; the checkpoint at ``out`` is rewritten after every epoch
    (``model``: the weights inference loads, for NoMaD their moving average; ``trained``: NoMaD's raw weights)."""
    torch.manual_seed(config.seed)
    model = build_network(config.model, config.architecture)
    dataset = _dataset(data_dir, model, config)
    model = model.to(config.device, memory_format=torch.channels_last)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.rate)
    average = ExponentialMovingAverage(model) if config.model == "nomad" else None
    loss_of = nomad_loss if config.model == "nomad" else vint_loss
    start = 0
    if out.exists():
        state = torch.load(out, map_location=config.device, weights_only=True)
        if state.get("kind") != config.model or state.get("architecture") != _plain(config.architecture):
            raise ValueError(f"{out}: a checkpoint of {state.get('kind')} {state.get('architecture')}, not of "
                             f"{config.model} {_plain(config.architecture)}; give another --out")
        model.load_state_dict(state["trained" if average else "model"], strict=True)
        optimiser.load_state_dict(state["optimizer"])
        if average:
            average = ExponentialMovingAverage(model, int(state["ema_updates"]))
            average.model.load_state_dict(state["model"], strict=True)
        start = int(state["epoch"]) + 1
        log(f"resuming from {out} after epoch {start - 1}")
    generator = torch.Generator()
    schedule = TrainConfig(lr=config.rate, warmup_steps=config.warmup_steps)  # for learning_rate's warm-up
    step = int(state["step"]) if start else 0
    for epoch in range(start, config.epochs):
        began = time.perf_counter()
        _seed_epoch(dataset, generator, config.seed, epoch)
        model.train()
        losses = []
        for batch in frame_batches(dataset, config.batch, config.run):
            for group in optimiser.param_groups:
                group["lr"] = learning_rate(step, schedule)
            loss = loss_of(model, batch.to(config.device), generator)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            if average:
                average.update(model)
            losses.append(loss.item())
            step += 1
            if len(losses) % PROGRESS_EVERY == 0:
                log(f"epoch {epoch}: {len(losses)} batches, mean loss {np.mean(losses[-PROGRESS_EVERY:]):.4f} over the "
                    f"last {PROGRESS_EVERY}, {time.perf_counter() - began:.0f} s")
        if config.model == "vint":
            recalibrate_batch_norm(model, itertools.islice(frame_batches(dataset, config.batch, config.run),
                                                           BN_CALIBRATION_BATCHES),
                                   lambda b: model.outputs(_tokens(model, b.to(config.device))))
        record = {"model": (average.model if average else model).state_dict(), "optimizer": optimiser.state_dict(),
                  "epoch": epoch, "kind": config.model, "architecture": _plain(config.architecture),
                  "metric_waypoint_spacing": dataset.spacing, "step": step}
        if average:
            record |= {"trained": model.state_dict(), "ema_updates": average.updates}
        with atomic_path(out) as tmp:
            torch.save(record, tmp)
        log(f"epoch {epoch}: mean loss {np.mean(losses):.4f} over {len(losses)} batches in "
            f"{time.perf_counter() - began:.0f} s; saved {out}")
    return out


def _plain(architecture: dict) -> dict:
    """The architecture with tuples as lists (as a checkpoint stores it)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in architecture.items()}
