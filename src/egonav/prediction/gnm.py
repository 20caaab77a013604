"""GNM in plain torch with the released model's module names (no torchvision, no official package).

Architecture: two MobileNetV2 feature stacks (observation: 6 frames = 18 channels; goal: the 6 frames
plus the goal = 21 channels), global average pooling, MLP encoders, a 2048→256→32 fusion, a temporal
distance head and a 5-waypoint action head (x, y cumulative; cos, sin normalised). Preprocessing:
centre crop to 4:3, bicubic resize to 85×64, ImageNet normalisation, frames oldest → newest.

Output units are normalised: the official deployment multiplies x, y by max_v / frame_rate
(0.2 / 4 = 0.05 m per unit); ``PredictionConfig.metres_per_unit`` holds that factor.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from torch import nn
from torch.nn import functional as F

from egonav.checkpoints import CheckpointError, load_state_dict_file, strict_load
from egonav.prediction import PredictionConfig
from egonav.prediction.base import SubgoalQuery, WaypointPrediction

__all__ = ["GNM", "GnmPredictor", "load_gnm", "normalise_frames", "preprocess_frames", "resize_frame", "torch_runner",
           "waypoint_actions"]

IMAGE_SIZE = (85, 64)  # (width, height)
GOAL_CACHE_SIZE = 16  # preprocessed subgoal images kept (the route's next few views; a temporal-distance window's 10)
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
_SETTING = ((1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1), (6, 160, 3, 2), (6, 320, 1, 1))


def _conv_bn_relu6(inp: int, out: int, kernel: int, stride: int = 1, groups: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(inp, out, kernel, stride, (kernel - 1) // 2, groups=groups, bias=False),
                         nn.BatchNorm2d(out), nn.ReLU6(inplace=True))


class InvertedResidual(nn.Module):
    """MobileNetV2 block; parameters under ``conv.*`` as in the released checkpoint."""

    def __init__(self, inp: int, oup: int, stride: int, expand_ratio: int) -> None:
        super().__init__()
        hidden = int(round(inp * expand_ratio))
        self.use_residual = stride == 1 and inp == oup
        layers: list[nn.Module] = []
        if expand_ratio != 1:
            layers.append(_conv_bn_relu6(inp, hidden, 1))
        layers += [_conv_bn_relu6(hidden, hidden, 3, stride, groups=hidden),
                   nn.Conv2d(hidden, oup, 1, bias=False), nn.BatchNorm2d(oup)]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_residual else self.conv(x)


def mobilenet_v2_features(in_channels: int) -> nn.Sequential:
    """The 19-entry MobileNetV2 feature stack (width 1.0), first convolution taking ``in_channels``."""
    layers: list[nn.Module] = [_conv_bn_relu6(in_channels, 32, 3, 2)]
    inp = 32
    for t, c, n, s in _SETTING:
        for i in range(n):
            layers.append(InvertedResidual(inp, c, s if i == 0 else 1, t))
            inp = c
    layers.append(_conv_bn_relu6(inp, 1280, 1))
    return nn.Sequential(*layers)


def waypoint_actions(raw: torch.Tensor, length: int, learn_angle: bool) -> torch.Tensor:
    """The action head's (B, length·(4 or 2)) output → (B, length, 4 or 2) waypoints: x, y summed over the
    sequence, (cos, sin) L2-normalised (GNM's and ViNT's reading)."""
    raw = raw.reshape(-1, length, 4 if learn_angle else 2)
    xy = torch.cumsum(raw[:, :, :2], dim=1)
    return torch.cat([xy, F.normalize(raw[:, :, 2:], dim=-1)], dim=2) if learn_angle else xy


class GNM(nn.Module):
    """The GNM network; ``GNM(5, 5, True, 1024, 1024)`` is the released configuration."""

    def __init__(self, context_size: int = 5, len_traj_pred: int = 5, learn_angle: bool = True,
                 obs_encoding_size: int = 1024, goal_encoding_size: int = 1024) -> None:
        super().__init__()
        self.context_size, self.len_trajectory_pred, self.learn_angle = context_size, len_traj_pred, learn_angle
        self.num_action_params = 4 if learn_angle else 2
        self.obs_mobilenet = mobilenet_v2_features(3 * (context_size + 1))
        self.compress_observation = nn.Sequential(nn.Linear(1280, obs_encoding_size), nn.ReLU())
        self.goal_mobilenet = mobilenet_v2_features(3 * (context_size + 2))
        self.compress_goal = nn.Sequential(nn.Linear(1280, 1024), nn.ReLU(), nn.Linear(1024, goal_encoding_size), nn.ReLU())
        self.linear_layers = nn.Sequential(nn.Linear(obs_encoding_size + goal_encoding_size, 256), nn.ReLU(),
                                           nn.Linear(256, 32), nn.ReLU())
        self.dist_predictor = nn.Sequential(nn.Linear(32, 1))
        self.action_predictor = nn.Sequential(nn.Linear(32, len_traj_pred * self.num_action_params))

    def encode(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The fused 32-d feature z of (B, 3(C+1), H, W) observations and (B, 3, H, W) goals."""
        o = self.compress_observation(torch.flatten(F.adaptive_avg_pool2d(self.obs_mobilenet(obs), 1), 1))
        g_map = self.goal_mobilenet(torch.cat([obs, goal], dim=1))
        g = self.compress_goal(torch.flatten(F.adaptive_avg_pool2d(g_map, 1), 1))
        return self.linear_layers(torch.cat([o, g], dim=1))

    def forward(self, obs: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(distance (B, 1), actions (B, len_traj_pred, 4 or 2)) in normalised units."""
        z = self.encode(obs, goal)
        return self.dist_predictor(z), waypoint_actions(self.action_predictor(z), self.len_trajectory_pred,
                                                        self.learn_angle)


def _crop_4_3(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    if w > h:
        new_w = int(h * 4 / 3)
        left = int(round((w - new_w) / 2.0))
        return img[:, left:left + new_w] if new_w < w else img
    new_h = int(w / (4 / 3))
    top = int(round((h - new_h) / 2.0))
    return img[top:top + new_h] if new_h < h else img


def resize_frame(img: np.ndarray, size: tuple[int, int] = IMAGE_SIZE, crop: bool = True) -> np.ndarray:
    """RGB uint8 frame → (height, width, 3) uint8 of ``size`` (width, height): 4:3 centre crop (GNM's; ``crop``)
    and bicubic resize (the official preprocessing)."""
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"frames must be H×W×3 uint8, got {img.shape} {img.dtype}")
    return np.asarray(Image.fromarray(_crop_4_3(img) if crop else img).resize(size, Image.BICUBIC))


def normalise_frames(small: list[np.ndarray]) -> np.ndarray:
    """Resized frames (64, 85, 3), uint8 or float in 0…255 → (1, 3·N, 64, 85) float32, ImageNet-normalised."""
    chunks = [((np.asarray(f, dtype=np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)
              for f in small]
    return np.ascontiguousarray(np.concatenate(chunks, axis=0)[None], dtype=np.float32)


def preprocess_frames(images: list[np.ndarray], size: tuple[int, int] = IMAGE_SIZE, crop: bool = True) -> np.ndarray:
    """RGB uint8 frames → (1, 3·N, height, width) float32: 4:3 centre crop (``crop``), bicubic resize to ``size``
    (width, height), ImageNet normalisation."""
    return normalise_frames([resize_frame(img, size, crop) for img in images])


def load_gnm(path: str | Path, config: PredictionConfig | None = None) -> GNM:
    """Load a GNM checkpoint strictly: the official file (a pickled model under ``model``, read without
    the official classes, DataParallel unwrapped) or a plain state_dict."""
    config = config or PredictionConfig()
    state = load_state_dict_file(path)
    state = {k.removeprefix("module."): v for k, v in state.items()}
    try:
        in_channels = state["obs_mobilenet.0.0.weight"].shape[1]
        action_out = state["action_predictor.0.weight"].shape[0]
        goal_size = state["compress_goal.2.weight"].shape[0]
        obs_size = state["compress_observation.0.weight"].shape[0]
    except KeyError as err:
        raise CheckpointError(f"{path}: not a GNM checkpoint (no key {err})") from None
    context = in_channels // 3 - 1
    if context != config.context_size:
        raise CheckpointError(f"{path}: the checkpoint has context size {context}, the configuration {config.context_size}")
    learn_angle = action_out % 4 == 0 and action_out // 4 in (5, 8)
    model = GNM(context, action_out // (4 if learn_angle else 2), learn_angle, obs_size, goal_size)
    strict_load(model, state, f"GNM(context {context}, {action_out} action outputs)")
    return model.eval()


Runner = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""(obs (1, 18, 64, 85), goal (1, 3, 64, 85)) float32 → (distance (1, 1), actions (1, 5, 4)) numpy arrays (other
networks: their frame size and context, actions (1, K, 4 or 2))."""


def torch_runner(model: GNM, device: str = "cpu") -> Runner:
    """A GNM runner on torch (the process's inference threads, :mod:`egonav.runtime`)."""
    from egonav.runtime import apply_torch_threads

    apply_torch_threads()
    model = model.eval().to(device)

    @torch.no_grad()
    def run(obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, actions = model(torch.from_numpy(obs).to(device), torch.from_numpy(goal).to(device))
        return dist.cpu().numpy(), actions.cpu().numpy()

    return run


class GnmPredictor:
    """The waypoint predictor around a GNM (torch or ONNX), with context frames at the training spacing.

    Frames are kept for the last ``context_size × spacing`` seconds; the context for the current
    frame at time t is, for k = context_size … 1, the kept frame nearest to t − k·spacing, then the
    current frame: the same spacing (0.25 s) whatever the camera rate. Context not yet full (the first
    second of an episode): slots before the first frame repeat the oldest frame, so predictions start at
    once (the official deployment instead waits until its queue is full).
    """

    def __init__(self, run: Runner, config: PredictionConfig | None = None, name: str = "gnm",
                 image_size: tuple[int, int] = IMAGE_SIZE, crop: bool = True) -> None:
        """``run``: the network; ``image_size`` (width, height) and ``crop`` (GNM's 4:3 centre crop): its
        input frames. A ``run`` with a ``reset()`` (a sampler's seed) is reset with the predictor."""
        self.run = run
        self.config = config or PredictionConfig()
        self.name = name
        self.image_size, self.crop = image_size, crop
        self._frames: deque[tuple[float, np.ndarray, np.ndarray]] = deque()  # (time, frame, preprocessed (3, 64, 85))
        self._goals: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # id(image) → (image, preprocessed)

    @classmethod
    def from_checkpoint(cls, path: str | Path, config: PredictionConfig | None = None, device: str = "cpu") -> GnmPredictor:
        return cls(torch_runner(load_gnm(path, config), device), config, name=f"gnm:{Path(path).name}")

    def reset(self) -> None:
        self._frames.clear()
        self._goals.clear()
        if hasattr(self.run, "reset"):
            self.run.reset()

    def push(self, rgb: np.ndarray, time_s: float) -> None:
        """Keep frame ``rgb`` taken at ``time_s`` (s) for the context; it is preprocessed once, here."""
        if self._frames and time_s < self._frames[-1][0]:
            raise ValueError(f"frame time {time_s} s is earlier than the previous frame's {self._frames[-1][0]} s")
        self._frames.append((float(time_s), rgb, normalise_frames([resize_frame(rgb, self.image_size, self.crop)])[0]))
        horizon = self.config.context_size * self.config.context_spacing_s + self.config.context_spacing_s
        while len(self._frames) > 1 and self._frames[1][0] <= time_s - horizon:
            self._frames.popleft()

    def _context_picks(self) -> list[int]:
        """Indices into the kept frames of the context, oldest first, the current frame last."""
        if not self._frames:
            raise ValueError("no frame has been pushed yet")
        times = np.array([f[0] for f in self._frames])
        now = times[-1]
        return [int(np.argmin(np.abs(times - (now - k * self.config.context_spacing_s))))
                for k in range(self.config.context_size, 0, -1)] + [len(times) - 1]

    def context(self) -> list[np.ndarray]:
        """The context_size + 1 frames, oldest first, the current frame last."""
        return [self._frames[i][1] for i in self._context_picks()]

    def _goal(self, image: np.ndarray) -> np.ndarray:
        """The preprocessed goal image, remembered for the few map views that are subgoals in turn (the
        cache holds the image, so its id stays its own while cached)."""
        cached = self._goals.get(id(image))
        if cached is None or cached[0] is not image:
            if len(self._goals) >= GOAL_CACHE_SIZE:
                self._goals.pop(next(iter(self._goals)))
            cached = self._goals[id(image)] = (image, preprocess_frames([image], self.image_size, self.crop))
        return cached[1]

    def _obs(self) -> np.ndarray:
        return np.concatenate([self._frames[i][2] for i in self._context_picks()])[None]

    def distances(self, images: list[np.ndarray]) -> np.ndarray:
        """The network's temporal distance from the current context to each goal image (one batch)."""
        obs, goals = self._obs(), np.concatenate([self._goal(image) for image in images])
        if hasattr(self.run, "distances"):
            return np.asarray(self.run.distances(obs, goals)).ravel()
        return np.asarray(self.run(np.repeat(obs, len(images), axis=0), goals)[0]).ravel()

    def predict(self, query: SubgoalQuery) -> WaypointPrediction:
        obs = self._obs()
        dist, actions = self.run(obs, self._goal(query.image))
        a = np.asarray(actions[0], dtype=np.float64)
        xy = a[:, :2] * self.config.metres_per_unit
        if a.shape[1] == 4:
            yaw = np.arctan2(a[:, 3], a[:, 2])
        else:  # no angle head: heading along the predicted path
            yaw = np.arctan2(np.diff(np.r_[0.0, xy[:, 1]]), np.diff(np.r_[0.0, xy[:, 0]]))
        waypoints = np.column_stack([xy, yaw])
        return WaypointPrediction(waypoints[self.config.waypoint_index], waypoints, float(np.asarray(dist).ravel()[0]))
