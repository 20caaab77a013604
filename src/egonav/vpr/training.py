"""Training ``vpr-sim`` on ``egonav dataset export-vpr`` data: multi-similarity loss with MixVPR's mining.

Places are defined by pose, not by folder: two images are a positive pair when they come from the same
scene, lie within ``positive_radius_m`` (0.5 m) of each other and face within ``positive_yaw_deg``
(30°) of each other; a negative pair when they come from different scenes, lie beyond
``negative_radius_m`` (2 m), or lie in different rooms more than ``room_guard_m`` (1 m) apart (our guard:
two views a step either side of a doorway are neither); all other pairs are left out of the loss.

A batch holds ``places_per_scene`` places (all their images) of each of ``scenes_per_batch`` scenes, so
most negatives are the hard ones of the same building; with ``run_length`` > 1 a scene's places come as
runs of that many consecutive places along its tour, so that pairs a spacing or two apart (the ones that
decide where along a corridor an image was taken) are in the batch too. Mining and loss are MixVPR's (its
training uses pytorch-metric-learning's ``MultiSimilarityMiner(epsilon=0.1)`` and
``MultiSimilarityLoss(alpha=1, beta=50, base=0)``), written here on cosine similarities S:

* mining, per anchor a: keep a negative n when S_an + ε > min over positives S_ap, a positive p when
  S_ap − ε < max over negatives S_an;
* loss_a = (1/α)·log(1 + Σ_p exp(−α(S_ap − λ))) + (1/β)·log(1 + Σ_n exp(β(S_an − λ))) over the kept
  pairs, averaged over the anchors that kept a pair.

Deviations from MixVPR's recipe (SGD at 0.05 with step decay, 4 images per place, 120 places per batch,
RandAugment, an ImageNet-pretrained ResNet): the network is small and starts from scratch, so AdamW
(lr 1e-3, weight decay 1e-4) with a 100-step warm-up and cosine decay per step; batches of 4 × 8 places;
augmentation is a per-image brightness, contrast and colour-balance jitter (the renderer already varies
the lighting, the viewpoint and people in view). Sampling is seeded from (seed, epoch), so a run resumed
from its checkpoint (written atomically after every epoch) draws the same batches as one never stopped.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from PIL import Image

from egonav.files import atomic_path
from egonav.vpr.vpr_sim import INPUT_SIZE, build_vpr_sim_net, preprocess_tensor

__all__ = ["PlaceViews", "VprTrainConfig", "draw_places", "load_views", "multi_similarity_loss", "pair_masks", "train_vpr"]


@dataclass(frozen=True)
class VprTrainConfig:
    """Training settings: batch shape (scenes × places, all images of each place; a scene's places drawn as
    runs of ``run_length``), AdamW, the pair rules (metres, degrees) and the loss and miner constants (see
    the module doc)."""

    epochs: int = 10
    scenes_per_batch: int = 4
    places_per_scene: int = 8
    run_length: int = 1
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    positive_radius_m: float = 0.5
    positive_yaw_deg: float = 30.0
    negative_radius_m: float = 2.0
    room_guard_m: float = 1.0
    alpha: float = 1.0
    beta: float = 50.0
    base: float = 0.0
    epsilon: float = 0.1
    seed: int = 0
    device: str = "cpu"


@dataclass(frozen=True, eq=False)
class PlaceViews:
    """All images of a dataset in memory: ``images`` (N, 120, 160, 3) uint8, and per image its ``scene``
    index, ``place`` (index over the whole dataset), pose ``xy`` (m) and ``yaw`` (rad), and ``room``."""

    images: np.ndarray
    scene: np.ndarray
    place: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    room: np.ndarray
    scene_names: tuple[str, ...]


def load_views(data_dir: str | Path, log: Callable[[str], None] = print) -> PlaceViews:
    """Read every scene folder of an exported dataset (ValueError naming the problem when it is not one)."""
    data_dir = Path(data_dir)
    if not (data_dir / "dataset.yaml").is_file():
        raise ValueError(f"{data_dir}: not a place-recognition dataset (no dataset.yaml; write one with "
                         "`egonav dataset export-vpr`)")
    info = yaml.safe_load((data_dir / "dataset.yaml").read_text())
    if not isinstance(info, dict) or info.get("name") != "egonav_vpr":
        raise ValueError(f"{data_dir / 'dataset.yaml'}: not written by `egonav dataset export-vpr`")
    folders = sorted(p.parent for p in data_dir.glob("*/images.csv"))
    if not folders:
        raise ValueError(f"{data_dir}: no scene folders with images.csv")
    images, columns, place_offset, started = [], {k: [] for k in ("scene", "place", "x", "y", "yaw", "room")}, 0, time.time()
    for s, folder in enumerate(folders):
        with open(folder / "images.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            path = folder / f"{int(row['place']):04d}" / f"{row['image']}.jpg"
            with Image.open(path) as im:  # box average as at deployment (its 2×2 reduce rounds within 1 level)
                images.append(np.asarray(im.convert("RGB").resize(INPUT_SIZE, Image.BOX)))
            columns["scene"].append(s)
            columns["place"].append(place_offset + int(row["place"]))
            for key in ("x", "y", "yaw"):
                columns[key].append(float(row[key]))
            columns["room"].append(int(row["room"]))
        place_offset += 1 + max(int(r["place"]) for r in rows)
    log(f"{len(images)} images of {place_offset} places in {len(folders)} scenes read in {time.time() - started:.0f} s")
    return PlaceViews(np.stack(images), np.asarray(columns["scene"]), np.asarray(columns["place"]),
                      np.column_stack([columns["x"], columns["y"]]), np.asarray(columns["yaw"]),
                      np.asarray(columns["room"]), tuple(p.name for p in folders))


def pair_masks(scene: torch.Tensor, xy: torch.Tensor, yaw: torch.Tensor, room: torch.Tensor,
               config: VprTrainConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """(positive, negative) boolean (B, B) masks of a batch from the images' poses (see the module doc)."""
    same_scene = scene[:, None] == scene[None, :]
    distance = torch.cdist(xy, xy)
    turn = torch.remainder(yaw[:, None] - yaw[None, :] + math.pi, 2 * math.pi) - math.pi
    tol = 1e-5  # float32 rounding: a pair exactly at the limits is a positive
    positive = (same_scene & (distance <= config.positive_radius_m + tol)
                & (turn.abs() <= math.radians(config.positive_yaw_deg) + tol))
    positive &= ~torch.eye(len(scene), dtype=torch.bool, device=scene.device)
    other_room = (room[:, None] != room[None, :]) & (distance > config.room_guard_m)
    negative = ~same_scene | (distance > config.negative_radius_m) | other_room
    return positive, negative & ~positive


def multi_similarity_loss(descriptors: torch.Tensor, positive: torch.Tensor, negative: torch.Tensor,
                          config: VprTrainConfig) -> torch.Tensor:
    """The mined multi-similarity loss of unit-L2 ``descriptors`` (B, D) (see the module doc)."""
    sim = descriptors @ descriptors.T
    big = torch.finfo(sim.dtype).max
    min_positive = torch.where(positive, sim, torch.full_like(sim, big)).amin(dim=1, keepdim=True)
    max_negative = torch.where(negative, sim, torch.full_like(sim, -big)).amax(dim=1, keepdim=True)
    hard_negative = negative & (sim + config.epsilon > min_positive)
    hard_positive = positive & (sim - config.epsilon < max_negative)

    def log_one_plus_sum_exp(x: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        x = torch.where(keep, x, torch.full_like(x, -math.inf))
        return torch.logsumexp(torch.cat([torch.zeros_like(x[:, :1]), x], dim=1), dim=1)

    loss = (log_one_plus_sum_exp(-config.alpha * (sim - config.base), hard_positive) / config.alpha
            + log_one_plus_sum_exp(config.beta * (sim - config.base), hard_negative) / config.beta)
    anchors = hard_positive.any(dim=1) | hard_negative.any(dim=1)
    return loss[anchors].mean() if anchors.any() else sim.sum() * 0.0


def _steps_per_epoch(views: PlaceViews, config: VprTrainConfig) -> int:
    """Batches per epoch: about every place once."""
    return max(1, len(np.unique(views.place)) // (config.scenes_per_batch * config.places_per_scene))


def _batches(views: PlaceViews, config: VprTrainConfig, epoch: int) -> list[np.ndarray]:
    """The image indices of every batch of ``epoch``, seeded by (seed, epoch)."""
    rng = np.random.default_rng([config.seed, epoch])
    places_of = [np.unique(views.place[views.scene == s]) for s in range(len(views.scene_names))]
    order = np.argsort(views.place, kind="stable")  # each place's images, in index order, in one pass
    places, starts = np.unique(views.place[order], return_index=True)
    images_of = dict(zip(places.tolist(), np.split(order, starts[1:])))
    weights = np.array([len(p) for p in places_of], dtype=float)
    batches = []
    for _ in range(_steps_per_epoch(views, config)):
        scenes = rng.choice(len(places_of), size=min(config.scenes_per_batch, len(places_of)), replace=False,
                            p=weights / weights.sum())
        chosen = [draw_places(places_of[s], config, rng) for s in scenes]
        batches.append(np.concatenate([images_of[int(p)] for p in np.concatenate(chosen)]))
    return batches


def draw_places(places: np.ndarray, config: VprTrainConfig, rng: np.random.Generator) -> np.ndarray:
    """About ``places_per_scene`` of a scene's ``places`` (ids in tour order) as runs of ``run_length``
    consecutive ones (a run brings the pairs a place spacing or two apart into the batch); each once."""
    run = min(config.run_length, len(places))
    starts = len(places) - run + 1
    first = rng.choice(starts, size=min(max(1, config.places_per_scene // run), starts), replace=False)
    index = (first[:, None] + np.arange(run)).ravel()
    _, where = np.unique(index, return_index=True)
    return places[index[np.sort(where)]]


def _jitter(x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Per-image brightness (±25 grey levels), contrast (×0.75–1.25) and colour balance (×0.9–1.1) of
    (B, H, W, 3) float images in 0–255."""
    b = x.shape[0]
    u = torch.rand(b, 5, generator=generator)
    gain = (0.75 + 0.5 * u[:, :1]).view(b, 1, 1, 1) * (0.9 + 0.2 * torch.rand(b, 1, 1, 3, generator=generator))
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    return ((x - mean) * gain + mean + (u[:, 1:2] * 50 - 25).view(b, 1, 1, 1)).clamp(0, 255)


def _learning_rate(step: int, total: int, config: VprTrainConfig) -> float:
    if step < config.warmup_steps:
        return config.lr * (step + 1) / config.warmup_steps
    return config.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, step / max(total, 1))))


def train_vpr(data_dir: str | Path, out_file: str | Path, config: VprTrainConfig = VprTrainConfig(),
              log: Callable[[str], None] = print) -> Path:
    """Train (or resume from ``out_file``) and write a checkpoint after every epoch; return its path."""
    out_file = Path(out_file)
    device = torch.device(config.device)
    views = load_views(data_dir, log)
    model = build_vpr_sim_net().to(device)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    start = 0
    if out_file.is_file():
        state = torch.load(out_file, map_location=device, weights_only=True)
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        start = int(state["epoch"]) + 1
        log(f"resuming {out_file} after epoch {start}")
    steps_per_epoch = _steps_per_epoch(views, config)
    total = steps_per_epoch * config.epochs
    images = torch.from_numpy(views.images)
    labels = [torch.from_numpy(a) for a in (views.scene, views.xy.astype(np.float32), views.yaw.astype(np.float32),
                                            views.room)]
    for epoch in range(start, config.epochs):
        model.train()
        generator = torch.Generator().manual_seed(config.seed * 1000 + epoch)
        losses, hits, started = [], [], time.time()
        for k, batch in enumerate(_batches(views, config, epoch)):
            for group in optimiser.param_groups:
                group["lr"] = _learning_rate(epoch * steps_per_epoch + k, total, config)
            index = torch.from_numpy(batch)
            x = preprocess_tensor(_jitter(images[index].float(), generator)).to(device)
            positive, negative = pair_masks(*(a[index].to(device) for a in labels), config)
            descriptors = model(x)
            loss = multi_similarity_loss(descriptors, positive, negative, config)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
            with torch.no_grad():
                sim = descriptors @ descriptors.T
                sim.fill_diagonal_(-2.0)
                has = positive.any(dim=1)
                hits.append(float(positive[torch.arange(len(sim)), sim.argmax(dim=1)][has].float().mean()))
        state = {"model": model.state_dict(), "optimiser": optimiser.state_dict(), "epoch": epoch,
                 "config": asdict(config), "images": len(views.images), "scenes": len(views.scene_names)}
        with atomic_path(out_file) as tmp:
            torch.save(state, tmp)
        log(f"epoch {epoch + 1}/{config.epochs}: loss {np.mean(losses):.4f}, nearest other image a positive "
            f"{np.mean(hits):.1%} ({time.time() - started:.0f} s, {len(losses)} steps)")
    return out_file
