"""What the agent consumes and returns: sensor observations and velocity commands."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera

__all__ = ["Command", "Observation"]


@dataclass(frozen=True, eq=False)
class Observation:
    """One RGB-D frame.

    Attributes:
        rgb: H×W×3 uint8; depth: H×W float32 planar metres, NaN invalid.
        camera: intrinsics matching the images; mount: the camera's pose on the robot.
        time_s: capture time in seconds.
        labels: H×W uint8 semantic labels where a simulator provides them (``egonav.sim.scene.Semantic``), else None.
    """

    rgb: np.ndarray
    depth: np.ndarray
    camera: PinholeCamera
    mount: CameraMount
    time_s: float
    labels: np.ndarray | None = None

    def __post_init__(self) -> None:
        expected = (self.camera.height, self.camera.width)
        if self.rgb.shape != (*expected, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be {expected[0]}×{expected[1]}×3 uint8, got {self.rgb.shape} {self.rgb.dtype}")
        if self.depth.shape != expected or self.depth.dtype != np.float32:
            raise ValueError(f"depth must be {expected[0]}×{expected[1]} float32 metres, got {self.depth.shape} {self.depth.dtype}")
        if self.labels is not None and self.labels.shape != expected:
            raise ValueError(f"labels must be {expected[0]}×{expected[1]}, got {self.labels.shape}")


@dataclass(frozen=True)
class Command:
    """A velocity command in the base frame: forward speed (m/s) and yaw rate (rad/s, CCW positive)."""

    v_mps: float
    omega_radps: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_mps) and math.isfinite(self.omega_radps)):
            raise ValueError(f"command must be finite, got v={self.v_mps}, omega={self.omega_radps}")

    @classmethod
    def stop(cls) -> Command:
        return cls(0.0, 0.0)
