"""Training GNM on trajectories in the official layout (``egonav dataset export``), in plain torch.

Samples follow the official recipe (``vint_train`` data and loss, as described in the reference sheet):

* a context of ``context_size`` past frames at 4 Hz plus the current one, oldest first;
* the goal is the same trajectory's frame ``d`` steps ahead with d uniform in 1 … 20, or, with
  probability 1/(20 + 1), a frame of another trajectory (a negative: distance label 20, no action);
* actions: the next 5 positions in the current robot frame divided by the metric waypoint spacing,
  with (cos, sin) of the relative yaw;
* action mask: 2 < d < 10 and not a negative;
* loss = α·1e-2·MSE(distance) + (1 − α)·masked MSE(actions), α = 0.5; Adam, lr 7e-4, betas (0.9, 0.98).

Images are centre-cropped to 4:3, resized bicubic to 85×64 and ImageNet-normalised (the same functions as
deployment); the resized frames are decoded once and kept in memory (85×64×3 bytes per frame).

Augmentation (``augment=True``, used by ``train_gnm``). The official recipe applies none besides the crop
and resize; our simulator's scenes are far less varied than the official real-world datasets, so we add two
label-consistent augmentations, drawn once per sample and applied to the context and the goal alike:
a horizontal mirror (probability 0.5; the labels' lateral coordinate and yaw sine change sign) and a
brightness/contrast jitter (gain 0.7–1.3, offset ±20 grey levels).

BatchNorm statistics (a deviation from the official loop). The running averages that eval mode uses lag
the weights while these change quickly early in training; measured on training samples after 4 epochs:
loss 0.393 in eval mode against 0.318 in train mode. After every epoch the statistics are therefore
re-estimated with the epoch's final weights (a cumulative average over ``BN_CALIBRATION_BATCHES``
training batches, no gradient), which brought the eval-mode loss to 0.316. Checkpoints (our own,
resumable) hold the state_dict, the optimiser state and the epoch.

Start of training (two more deviations; the architecture, its keys and the loss are unchanged). With the
official start (default initialisation, the full rate from the first step) the initial outputs are far
from the labels (loss 2.96 against 0.63 for the label means), and the first large updates switch off
most ReLUs of the 32-unit fusion layer: measured on the swerving drives, 26 of 32 units respond to a
batch at step 1, 6 at step 25, 5 through step 150, and in a model trained 5 epochs so only 8 of 32 (84
and 82 of the 1,024 units of the two compression layers) — it predicts a constant. Therefore
(``init_output_biases``) the distance head's bias starts at the mean distance label and the action
head's at straight ahead at one waypoint spacing per frame, and (``learning_rate``) the rate rises
linearly over the first ``warmup_steps`` steps. Together they keep 20–26 of the 32 units alive through
step 100. ``OFFICIAL_START`` (CLI ``--official-start``) restores the official start; the shipped gnm-sim
was trained with the default start.

Sampling (goals, negatives, augmentation, shuffle order) is seeded per epoch from (seed, epoch), so a run
resumed from its checkpoint draws the same samples as one that was never interrupted.
"""

from __future__ import annotations

import itertools
import pickle
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from PIL import Image
from torch.nn import functional as F

from egonav.files import atomic_path
from egonav.geometry import Pose2D
from egonav.prediction.gnm import GNM, IMAGE_SIZE, normalise_frames, resize_frame

__all__ = ["OFFICIAL_START", "TrainConfig", "TrajectoryDataset", "augmented", "expected_distance_label", "gnm_loss",
           "init_output_biases", "learning_rate", "recalibrate_batch_norm", "seed_epoch_sampling", "train_gnm"]

MAX_DIST, MIN_ACTION_DIST, MAX_ACTION_DIST = 20, 2, 10
ALPHA = 0.5
BN_CALIBRATION_BATCHES = 40


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 10
    batch: int = 64
    lr: float = 7e-4
    context_size: int = 5
    len_traj_pred: int = 5
    seed: int = 0
    device: str = "cpu"
    warmup_steps: int = 300
    heads_at_label_means: bool = True
    init: str | None = None  # start from these weights (a fine-tune): 'gnm-sim' or any file load_any_gnm reads


class TrajectoryDataset(torch.utils.data.Dataset):
    """Every frame with a full context and ``len_traj_pred`` future frames is a sample; goals (and augmentations,
    with ``augment``) are drawn per access. ``image_size`` (width, height): the frames' size in memory (GNM's and
    ViNT's 85×64, NoMaD's 96×96); ``learn_angle``: labels with (cos, sin) of the relative yaw; ``action_range``:
    the exclusive bounds of the goal distance (frames) at which actions are trained."""

    def __init__(self, root: Path, context_size: int = 5, len_traj_pred: int = 5, seed: int = 0,
                 augment: bool = False, image_size: tuple[int, int] = IMAGE_SIZE, learn_angle: bool = True,
                 action_range: tuple[int, int] = (MIN_ACTION_DIST, MAX_ACTION_DIST)) -> None:
        root = Path(root)
        info_path = root / "dataset.yaml"
        if not info_path.is_file():
            raise ValueError(f"{root}: not an exported dataset (no dataset.yaml)")
        self.spacing = float(yaml.safe_load(info_path.read_text())["metric_waypoint_spacing"])
        self.trajectories = []
        for folder in sorted(p for p in root.iterdir() if p.is_dir() and (p / "traj_data.pkl").is_file()):
            with open(folder / "traj_data.pkl", "rb") as f:
                data = pickle.load(f)
            pos, yaw = np.asarray(data["position"]), np.asarray(data["yaw"])
            frames = np.stack([_read_resized(folder / f"{i}.jpg", image_size) for i in range(len(pos))])
            self.trajectories.append((frames, pos, yaw))
        if not self.trajectories:
            raise ValueError(f"{root}: no trajectory folders with traj_data.pkl")
        self.context_size, self.len_traj_pred, self.augment = context_size, len_traj_pred, augment
        self.learn_angle, self.action_range = learn_angle, action_range
        self.index = [(t, i) for t, (_, pos, _) in enumerate(self.trajectories)
                      for i in range(context_size, len(pos) - len_traj_pred)]
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.index)

    def labels(self, t: int, i: int) -> np.ndarray:
        """(len_traj_pred, 4 or 2) action label of frame ``i`` of trajectory ``t``: future positions in the
        robot frame (x forward, y left) in waypoint spacings, and (with ``learn_angle``) (cos, sin) of the
        relative yaw."""
        _, pos, yaw = self.trajectories[t]
        local = self.robot_frame(t, i, pos[i + 1:i + 1 + self.len_traj_pred]) / self.spacing
        if not self.learn_angle:
            return local.astype(np.float32)
        dyaw = yaw[i + 1:i + 1 + self.len_traj_pred] - yaw[i]
        return np.column_stack([local, np.cos(dyaw), np.sin(dyaw)]).astype(np.float32)

    def robot_frame(self, t: int, i: int, points: np.ndarray) -> np.ndarray:
        """World points (..., 2) in the robot frame of frame ``i`` of trajectory ``t`` (m)."""
        _, pos, yaw = self.trajectories[t]
        return Pose2D(float(pos[i, 0]), float(pos[i, 1]), float(yaw[i])).inverse().apply(points)

    def draw_goal(self, t: int, i: int) -> tuple[np.ndarray, int, bool]:
        """(goal frame, distance label in frames, negative) for frame ``i`` of trajectory ``t``: the frame d
        ahead, d uniform in 1 … MAX_DIST (clipped at the trajectory's end), or with probability 1/(MAX_DIST + 1)
        a frame of another trajectory (a negative, label MAX_DIST)."""
        pos = self.trajectories[t][1]
        if self.rng.random() < 1.0 / (MAX_DIST + 1) and len(self.trajectories) > 1:
            other = int(self.rng.choice([u for u in range(len(self.trajectories)) if u != t]))
            frames = self.trajectories[other][0]
            return frames[int(self.rng.integers(len(frames)))], MAX_DIST, True
        d = min(int(self.rng.integers(1, MAX_DIST + 1)), len(pos) - 1 - i)
        return self.trajectories[t][0][i + d], d, False

    def action_mask(self, dist: int, negative: bool) -> float:
        """1.0 where the actions are trained: the distance inside ``action_range`` (exclusive) and not a negative."""
        low, high = self.action_range
        return float(low < dist < high and not negative)

    def __getitem__(self, k: int):
        t, i = self.index[k]
        frames = self.trajectories[t][0]
        context = list(frames[i - self.context_size:i + 1])
        goal, dist, negative = self.draw_goal(t, i)
        action = self.labels(t, i)
        images = context + [goal]
        if self.augment:
            images, action = self._augmented(images, action)
        stacked = normalise_frames(images)[0]
        return (torch.from_numpy(stacked[:-3].copy()), torch.from_numpy(stacked[-3:].copy()),
                torch.tensor([float(dist)]), torch.from_numpy(action), torch.tensor(self.action_mask(dist, negative)))

    def _augmented(self, images: list[np.ndarray], action: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        mirror, gain, offset = self.draw_augmentation()
        return augmented(images, action, mirror, gain, offset)

    def draw_augmentation(self) -> tuple[bool, float, float]:
        """(mirror, gain, offset): a horizontal mirror with probability 0.5, gain 0.7–1.3, offset ±20 grey levels."""
        return bool(self.rng.random() < 0.5), float(self.rng.uniform(0.7, 1.3)), float(self.rng.uniform(-20.0, 20.0))


def augmented(images, action: np.ndarray, mirror: bool, gain: float, offset: float):
    """(images, action) after a mirror (images flipped left-right; the labels' lateral coordinate and yaw sine
    change sign) and a brightness/contrast change, clipped to 0…255. ``images``: (…, H, W, 3) arrays."""
    if mirror:
        images = [img[..., ::-1, :] for img in images]
        action = action * np.array([1.0, -1.0, 1.0, -1.0][:action.shape[-1]], dtype=np.float32)
    return [np.clip(np.asarray(img, dtype=np.float32) * gain + offset, 0.0, 255.0) for img in images], action


def _read_resized(path: Path, size: tuple[int, int]) -> np.ndarray:
    with Image.open(path) as img:
        return resize_frame(np.asarray(img.convert("RGB")), size)


def gnm_loss(dist_pred, action_pred, dist, action, mask) -> torch.Tensor:
    """α·1e-2·MSE(distance) + (1 − α)·masked MSE(actions) (masked mean / (mean mask + 1e-2))."""
    dist_loss = F.mse_loss(dist_pred, dist)
    per_sample = ((action_pred - action) ** 2).mean(dim=(1, 2))
    action_loss = (per_sample * mask).mean() / (mask.mean() + 1e-2)
    return ALPHA * 1e-2 * dist_loss + (1 - ALPHA) * action_loss


OFFICIAL_START = {"warmup_steps": 0, "heads_at_label_means": False}


def expected_distance_label() -> float:
    """Mean distance label under the goal sampling (frames): d uniform in 1 … MAX_DIST, or MAX_DIST for a
    negative (probability 1/(MAX_DIST + 1)); ignores the clipping at a trajectory's end."""
    p_negative = 1.0 / (MAX_DIST + 1)
    return (1.0 - p_negative) * (MAX_DIST + 1) / 2.0 + p_negative * MAX_DIST


def init_output_biases(model: GNM) -> None:
    """Start the heads at the label means: distance = ``expected_distance_label()``; actions = straight
    ahead, one waypoint spacing per frame (raw per-step deltas (1, 0), angle (cos, sin) = (1, 0))."""
    with torch.no_grad():
        model.dist_predictor[0].bias.fill_(expected_distance_label())
        deltas = torch.zeros(model.len_trajectory_pred, model.num_action_params)
        deltas[:, 0] = 1.0
        if model.learn_angle:
            deltas[:, 2] = 1.0
        model.action_predictor[0].bias.copy_(deltas.flatten())


def learning_rate(step: int, config: TrainConfig) -> float:
    """Rate for optimiser step ``step`` (0-based, counted over all epochs): linear warm-up from
    lr / warmup_steps to lr over the first ``warmup_steps`` steps, then constant."""
    if config.warmup_steps <= 0:
        return config.lr
    return config.lr * min(1.0, (step + 1) / config.warmup_steps)


def recalibrate_batch_norm(model: torch.nn.Module, batches, forward) -> None:
    """Re-estimate every BatchNorm's running mean/variance as the cumulative average over ``batches`` with the
    current weights: ``forward(batch)`` runs the model in train mode, without gradient."""
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None
    model.train()
    with torch.no_grad():
        for batch in batches:
            forward(batch)
    for m, momentum in zip(norms, momenta):
        m.momentum = momentum
    model.eval()


def seed_epoch_sampling(dataset: TrajectoryDataset, shuffle: torch.Generator, seed: int, epoch: int) -> None:
    """Seed the dataset's draws (goals, negatives, augmentation) and the shuffle order of ``epoch`` from
    (``seed``, ``epoch``) alone."""
    sequence = np.random.SeedSequence([seed, epoch])
    dataset.rng = np.random.default_rng(sequence)
    shuffle.manual_seed(int(sequence.generate_state(1, np.uint64)[0]))


def _load_initial_weights(model: GNM, init: str, data_spacing_m: float) -> str:
    """Copy the weights of ``init`` into ``model`` (its waypoint unit must be the data's, within 1 %) and
    return what they were, for the checkpoint's record: the name and, for gnm-sim files, their epochs."""
    from egonav.checkpoints import CheckpointError
    from egonav.prediction.gnm_sim import load_any_gnm, load_gnm_sim

    if init == "gnm-sim" or str(init).endswith(".safetensors"):  # read once: weights and their metadata
        source, meta = load_gnm_sim(None if init == "gnm-sim" else init)
        spacing = float(meta["metric_waypoint_spacing"])
        history = f", fine-tuned from {meta['fine_tuned_from']}" if "fine_tuned_from" in meta else ""
        record = f"{Path(init).name} ({meta.get('epochs', '?')} epochs{history})"
    else:
        (source, spacing), record = load_any_gnm(init), Path(init).name
    if spacing is None or abs(spacing - data_spacing_m) > 0.01 * data_spacing_m:
        raise CheckpointError(f"{init}: waypoint unit {spacing} m does not match the data's {data_spacing_m} m; "
                              "a fine-tune must keep the unit its outputs are in")
    model.load_state_dict({k: v.float() for k, v in source.state_dict().items()}, strict=True)
    return record


def train_gnm(data_dir: Path, out: Path, config: TrainConfig, log=print) -> Path:
    """Train (or resume training of) a GNM; the checkpoint at ``out`` is rewritten after every epoch."""
    torch.manual_seed(config.seed)
    dataset = TrajectoryDataset(data_dir, config.context_size, config.len_traj_pred, config.seed, augment=True)
    shuffle = torch.Generator()
    loader = torch.utils.data.DataLoader(dataset, batch_size=config.batch, shuffle=True, num_workers=0,
                                         generator=shuffle)
    model = GNM(config.context_size, config.len_traj_pred, True, 1024, 1024)
    init = None
    if config.init is not None:
        init = _load_initial_weights(model, config.init, dataset.spacing)
    elif config.heads_at_label_means:
        init_output_biases(model)
    model = model.to(config.device, memory_format=torch.channels_last)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr, betas=(0.9, 0.98))
    start = 0
    if out.exists():
        state = torch.load(out, map_location=config.device, weights_only=True)
        model.load_state_dict(state["model"], strict=True)
        optimiser.load_state_dict(state["optimizer"])
        start = int(state["epoch"]) + 1
        init = state.get("init")  # a resumed fine-tune keeps the record of where it started
        log(f"resuming from {out} after epoch {start - 1} (lr {config.lr:g})")
    for epoch in range(start, config.epochs):
        began = time.perf_counter()
        seed_epoch_sampling(dataset, shuffle, config.seed, epoch)
        model.train()
        losses = []
        for k, (obs, goal, dist, action, mask) in enumerate(loader):
            for group in optimiser.param_groups:  # the configured rate also wins over a resumed one (a step decay)
                group["lr"] = learning_rate(epoch * len(loader) + k, config)
            obs = obs.to(config.device, memory_format=torch.channels_last)
            goal = goal.to(config.device, memory_format=torch.channels_last)
            dist_pred, action_pred = model(obs, goal)
            loss = gnm_loss(dist_pred, action_pred, dist.to(config.device), action.to(config.device),
                            mask.to(config.device))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
        recalibrate_batch_norm(model, itertools.islice(loader, BN_CALIBRATION_BATCHES),
                               lambda batch: model(batch[0].to(config.device), batch[1].to(config.device)))
        with atomic_path(out) as tmp:
            torch.save({"model": model.state_dict(), "optimizer": optimiser.state_dict(), "epoch": epoch,
                        "metric_waypoint_spacing": dataset.spacing, **({"init": init} if init else {})}, tmp)
        log(f"epoch {epoch}: mean loss {np.mean(losses):.4f} over {len(losses)} batches in "
            f"{time.perf_counter() - began:.0f} s; saved {out}")
    return out
