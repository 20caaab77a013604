"""The simulated robot: a LoCoBot-like differential drive moved kinematically."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera
from egonav.params import StageConfig, param

__all__ = ["RobotConfig", "integrate_unicycle"]


@dataclass(frozen=True)
class RobotConfig(StageConfig):
    """Body, camera and motion limits of the simulated robot."""

    radius_m: float = param(0.18, doc="footprint radius", unit="m", source="DESIGN.md section 6 (LoCoBot)", lo=0.05, hi=1.0)
    height_m: float = param(0.95, doc="body height (boxes below it are obstacles)", unit="m",
                            source="LoCoBot with camera mast", lo=0.1, hi=2.5)
    camera_height_m: float = param(0.88, doc="optical centre above the floor", unit="m",
                                   source="DESIGN.md section 6 (LoCoBot)", lo=0.05, hi=2.5)
    camera_pitch_down_deg: float = param(
        20.0, doc="camera pitch below the horizon", unit="deg",
        source="our choice: the floor is seen from 0.57 m ahead (a level camera at 0.88 m first sees it at 1.17 m, "
        "beyond most predicted waypoints)", lo=-45.0, hi=60.0)
    hfov_deg: float = param(90.0, doc="horizontal field of view of the RGB-D camera", unit="deg",
                            source="paper section IV (90° HFOV)", lo=10.0, hi=170.0)
    width_px: int = param(320, doc="image width", unit="px", source="our choice", lo=16, hi=4096)
    height_px: int = param(240, doc="image height", unit="px", source="our choice (4:3)", lo=12, hi=4096)
    max_depth_m: float = param(10.0, doc="depth beyond this is invalid (NaN)", unit="m",
                               source="our choice (indoor RGB-D range)", lo=0.5, hi=100.0)
    max_speed_mps: float = param(0.7, doc="largest forward speed", unit="m/s", source="LoCoBot base (Kobuki 0.7 m/s)",
                                 lo=0.05, hi=5.0)
    max_reverse_mps: float = param(0.3, doc="largest reverse speed", unit="m/s", source="our choice", lo=0.0, hi=5.0)
    max_yaw_rate_radps: float = param(1.5, doc="largest turn rate", unit="rad/s", source="our choice (Kobuki π rad/s)",
                                      lo=0.05, hi=10.0)
    control_rate_hz: float = param(5.0, doc="commands per second", unit="Hz", source="DESIGN.md section 1 (5 Hz)",
                                   lo=0.5, hi=100.0)
    substeps: int = param(10, doc="collision checks per control period", source="our choice (2 cm at 0.5 m/s)",
                          lo=1, hi=1000)

    def camera(self) -> PinholeCamera:
        return PinholeCamera.from_fov(self.width_px, self.height_px, self.hfov_deg)

    def mount(self) -> CameraMount:
        return CameraMount(height_m=self.camera_height_m, pitch_down_deg=self.camera_pitch_down_deg)


def integrate_unicycle(pose: np.ndarray, v_mps: float, omega_radps: float, times_s: np.ndarray) -> np.ndarray:
    """Exact poses (K, 3) after constant (v, ω) for each time in ``times_s``, starting from (x, y, yaw)."""
    x, y, yaw = (float(p) for p in pose)
    t = np.asarray(times_s, dtype=float)
    heading = yaw + omega_radps * t
    if abs(omega_radps) < 1e-9:
        xs, ys = x + v_mps * t * math.cos(yaw), y + v_mps * t * math.sin(yaw)
    else:
        r = v_mps / omega_radps
        xs = x + r * (np.sin(heading) - math.sin(yaw))
        ys = y - r * (np.cos(heading) - math.cos(yaw))
    return np.stack([xs, ys, (heading + np.pi) % (2 * np.pi) - np.pi], axis=-1)
