"""Sensor validity at the agent's boundary: when the camera cannot be trusted, the robot stops.

:class:`SensorGuard` looks at every observation before any stage does and names the reason to hold
still: too little valid depth where the planner needs it, depth values implausible for metres, a frozen
camera, observation times that go backwards or jump, an observation older than the timeout. The agent
commands (0, 0) while a reason holds and resumes when valid data returns. Pixels without valid depth
are unknown, never free: :func:`clean_depth` gives them NaN (0 and inf included, the ROS conventions for
"no reading"), and the planner treats unknown floor as blocked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera, pixel_rays_base
from egonav.observation import Observation
from egonav.params import StageConfig, param

__all__ = ["SafetyConfig", "SensorFault", "SensorGuard", "clean_depth", "planning_view_mask"]

GUARD_STRIDE = 2  # the guard samples every second row and column


@dataclass(frozen=True)
class SafetyConfig(StageConfig):
    """When the agent stops for its sensors (all checks run on every observation)."""

    min_valid_depth_fraction: float = param(
        0.5, doc="hold when less than this fraction of the pixels that look at the floor within the planning "
        "horizon R0 have valid depth", source="our choice (RGB-D cameras lose up to a third of the floor on "
        "glossy or dark surfaces)", lo=0.0, hi=1.0)
    min_median_depth_m: float = param(0.05, doc="hold when the median valid depth is below this (a covered or "
                                      "broken sensor)", unit="m", source="our choice (below any camera's minimum "
                                      "range)", lo=0.0, hi=10.0)
    max_median_depth_m: float = param(20.0, doc="hold when the median valid depth is above this (depth in "
                                      "millimetres, or a broken sensor)", unit="m",
                                      source="our choice (indoor scenes; RGB-D range ≤ 10 m)", lo=0.1, hi=10000.0)
    frozen_timeout_s: float = param(1.0, doc="hold when the frames stay identical this long although the robot "
                                    "was commanded to move", unit="s", source="our choice (5 cycles at 5 Hz)",
                                    lo=0.0, lo_open=True, hi=60.0)
    max_frame_gap_s: float = param(1.0, doc="hold for one cycle when consecutive observations are further apart "
                                   "than this (and whenever time goes backwards)", unit="s",
                                   source="our choice (5 control periods)", lo=0.0, lo_open=True, hi=60.0)
    max_observation_age_s: float = param(0.5, doc="hold when the observation is older than this at the step's "
                                         "time (step(obs, now_s=...))", unit="s",
                                         source="our choice (2.5 control periods)", lo=0.0, lo_open=True, hi=60.0)


@dataclass(frozen=True)
class SensorFault:
    """Why the agent holds still: ``kind`` is one of 'time', 'time-backwards', 'stale', 'depth-coverage',
    'depth-range', 'frozen'; ``message`` says it for a person."""

    kind: str
    message: str


def clean_depth(depth: np.ndarray) -> np.ndarray:
    """Depth with every invalid reading (NaN, ±inf, ≤ 0) as NaN; the array itself when it has none."""
    with np.errstate(invalid="ignore"):
        invalid = ~(depth > 0) | ~np.isfinite(depth)
    if not invalid.any() or np.isnan(depth[invalid]).all():
        return depth
    return np.where(invalid, np.float32(np.nan), depth).astype(np.float32)


def planning_view_mask(camera: PinholeCamera, mount: CameraMount, horizon_m: float, stride: int = 1) -> np.ndarray:
    """Pixels (every ``stride``-th row and column) whose ray meets the floor within ``horizon_m`` of the robot:
    where the planner needs depth (an obstacle there shows nearer, so such a pixel is never legitimately empty)."""
    rays = pixel_rays_base(camera.subsampled(stride, stride), mount)
    origin = mount.base_t_optical()
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rays[:, 2] < 0, -origin[2] / rays[:, 2], np.inf)
    floor = origin[None, :2] + t[:, None] * rays[:, :2]
    reach = np.hypot(floor[:, 0], floor[:, 1])
    rows, cols = len(range(0, camera.height, stride)), len(range(0, camera.width, stride))
    return (np.isfinite(t) & (reach <= horizon_m)).reshape(rows, cols)


class SensorGuard:
    """The reasons to hold still, checked per observation; :meth:`reset` at the start of an episode."""

    def __init__(self, config: SafetyConfig, camera: PinholeCamera, mount: CameraMount, horizon_m: float) -> None:
        self.config = config
        self.view = planning_view_mask(camera, mount, horizon_m, GUARD_STRIDE)
        if not self.view.any():
            raise ValueError(f"the camera sees no floor within the planning horizon {horizon_m} m (pitch "
                             f"{mount.pitch_down_deg}° at {mount.height_m} m): nothing to check depth against")
        self.reset()

    def reset(self) -> None:
        self._last_time: float | None = None
        self._last_frame: tuple[np.ndarray, np.ndarray, float] | None = None
        self._identical_since: float | None = None
        self._frozen = False

    def check(self, obs: Observation, *, moving: bool, now_s: float | None = None) -> SensorFault | None:
        """Why the agent must not act on ``obs`` (None: it may). ``moving``: the commands since the last
        observation would have moved the robot; ``now_s``: the controller's clock, same time base as obs."""
        reason = self._timing(obs.time_s, now_s)
        if reason is None:
            reason = self._depth(obs.depth)
        frozen = self._frozen_camera(obs, moving)
        return reason or frozen

    def _timing(self, time_s: float, now_s: float | None) -> SensorFault | None:
        c = self.config
        if not math.isfinite(time_s):
            return SensorFault("time", f"observation time {time_s} is not finite")
        last, self._last_time = self._last_time, time_s
        if last is not None and time_s < last:
            return SensorFault("time-backwards", f"observation time went backwards ({time_s:.3f} s after {last:.3f} s)")
        if last is not None and time_s - last > c.max_frame_gap_s:
            return SensorFault("time", f"observation time jumped {time_s - last:.2f} s (more than "
                               f"{c.max_frame_gap_s:g} s)")
        if now_s is not None and now_s - time_s > c.max_observation_age_s:
            return SensorFault("stale", f"observation is {now_s - time_s:.2f} s old (more than "
                               f"{c.max_observation_age_s:g} s)")
        return None

    def _depth(self, depth: np.ndarray) -> SensorFault | None:
        c = self.config
        sampled = depth[::GUARD_STRIDE, ::GUARD_STRIDE]
        valid = np.isfinite(sampled)  # clean_depth has made every invalid reading NaN
        fraction = float(valid[self.view].mean())
        if fraction < c.min_valid_depth_fraction:
            return SensorFault("depth-coverage", f"too little valid depth where the planner looks: {fraction:.0%} "
                               f"of the floor view (needs {c.min_valid_depth_fraction:.0%})")
        median = float(np.median(sampled[valid]))
        if median > c.max_median_depth_m:
            return SensorFault("depth-range", f"implausible depth: median {median:.4g} m > {c.max_median_depth_m:g} m "
                               "(millimetres, or a broken sensor?)")
        if median < c.min_median_depth_m:
            return SensorFault("depth-range", f"implausible depth: median {median:.4g} m < {c.min_median_depth_m:g} m "
                               "(a covered or broken sensor?)")
        return None

    def _frozen_camera(self, obs: Observation, moving: bool) -> SensorFault | None:
        previous, self._last_frame = self._last_frame, (obs.rgb, obs.depth, obs.time_s)
        same = previous is not None and np.array_equal(previous[0], obs.rgb) and \
            np.array_equal(previous[1], obs.depth, equal_nan=True)
        if not same:
            self._identical_since, self._frozen = None, False
            return None
        if self._frozen:  # latched until a frame differs: a stopped robot cannot tell a frozen camera apart
            return SensorFault("frozen", "camera frozen: identical frames (held until the image changes)")
        if not moving:
            self._identical_since = None  # a robot that stands still sees the same frame
            return None
        if self._identical_since is None:
            self._identical_since = previous[2]  # the first of the identical frames
        if obs.time_s - self._identical_since >= self.config.frozen_timeout_s:
            self._frozen = True
            return SensorFault("frozen", f"camera frozen: identical frames for {obs.time_s - self._identical_since:.1f} s "
                               "while moving")
        return None
