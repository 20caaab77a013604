"""What real RGB-D cameras add to a rendered frame: exposure drift, pixel noise, motion blur when turning,
depth noise growing with range and holes at depth edges.

Off by default (the published benchmark renders clean frames); ``egonav bench --camera-effects`` turns the
model below on. Each episode draws its own effects from its seed, so a run is reproducible.

* Exposure: auto-exposure that hunts: the gain is 2^e with e an AR(1) process (0.9 per frame) of
  stationary spread ``exposure_stops`` (stops).
* RGB noise: Gaussian, ``rgb_noise`` grey levels (of 255) per channel.
* Motion blur: a horizontal box blur over the pixels the image moves during ``exposure_s`` at the
  robot's yaw rate (fx · |ω| · exposure_s pixels; 2.7 px at 1 rad/s with our 160 px focal length).
* Depth noise: Gaussian with σ(z) = ``depth_noise_per_m2`` · z², the axial error of structured-light
  sensors (1.425e-3 m⁻¹ for the Kinect, Khoshelham and Elberink, Sensors 2012).
* Edge holes: pixels where depth jumps by more than ``edge_jump`` of its value to a neighbour are
  invalid (NaN) with probability ``edge_hole_rate``, as stereo and structured-light sensors drop them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

__all__ = ["CameraEffects", "EffectsState"]


@dataclass(frozen=True)
class CameraEffects:
    """Parameters of the sensor model (see the module docstring)."""

    exposure_stops: float = 0.25
    rgb_noise: float = 2.0
    exposure_s: float = 1.0 / 60.0
    depth_noise_per_m2: float = 1.425e-3
    edge_jump: float = 0.1
    edge_hole_rate: float = 0.5

    def __post_init__(self) -> None:
        for name in ("exposure_stops", "rgb_noise", "exposure_s", "depth_noise_per_m2", "edge_jump"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"camera effect {name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.edge_hole_rate <= 1.0:
            raise ValueError(f"edge_hole_rate must be in [0, 1], got {self.edge_hole_rate}")

    def start(self, seed: int) -> EffectsState:
        """The effects of one episode."""
        rng = np.random.default_rng([int(seed), 0xCA3])
        return EffectsState(self, rng, float(rng.normal(0.0, self.exposure_stops)))


class EffectsState:
    """The running state of one episode's effects (the exposure process and the generator)."""

    def __init__(self, effects: CameraEffects, rng: np.random.Generator, exposure: float) -> None:
        self.effects, self.rng, self.exposure = effects, rng, exposure

    def apply(self, rgb: np.ndarray, depth: np.ndarray, yaw_rate_radps: float,
              fx_px: float) -> tuple[np.ndarray, np.ndarray]:
        """The frame a real camera would give: rgb H×W×3 uint8, depth H×W float32 metres (NaN invalid)."""
        e, rng = self.effects, self.rng
        self.exposure = 0.9 * self.exposure + float(rng.normal(0.0, e.exposure_stops * np.sqrt(1 - 0.81)))
        image = rgb.astype(np.float32) * np.float32(2.0**self.exposure)
        blur_px = fx_px * abs(yaw_rate_radps) * e.exposure_s
        if blur_px >= 1.5:
            image = uniform_filter1d(image, size=int(round(blur_px)), axis=1, mode="nearest")
        image += rng.normal(0.0, e.rgb_noise, image.shape).astype(np.float32)
        noisy = depth + (rng.standard_normal(depth.shape) * e.depth_noise_per_m2 * depth**2).astype(np.float32)
        jump = np.zeros(depth.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            dx = np.abs(np.diff(depth, axis=1)) > e.edge_jump * np.fmin(depth[:, 1:], depth[:, :-1])
            dy = np.abs(np.diff(depth, axis=0)) > e.edge_jump * np.fmin(depth[1:], depth[:-1])
        jump[:, 1:] |= dx
        jump[:, :-1] |= dx
        jump[1:] |= dy
        jump[:-1] |= dy
        noisy[jump & (rng.random(depth.shape) < e.edge_hole_rate)] = np.nan
        return np.clip(np.round(image), 0, 255).astype(np.uint8), noisy.astype(np.float32)
