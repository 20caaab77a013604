"""The direct controller of the baselines without a local planner: GNM's deployment PD law.

For a waypoint (dx, dy) in the base frame and the waypoint period DT (0.25 s):

* dx ≈ 0 and dy ≈ 0: v = 0, ω = heading / DT (turn in place toward the waypoint's heading);
* dx ≈ 0: v = 0, ω = sign(dy)·π / (2 DT);
* otherwise v = dx / DT, ω = arctan(dy / dx) / DT (arctan, not atan2: a waypoint behind gives v < 0,
  clipped to 0, and turns toward −arctan);

then v is clipped to [0, max_v] and ω to ±max_ω. The official limits are 0.2 m/s and 0.4 rad/s
(``deployment/config/robot.yaml``); egonav passes the planner's V0 and yaw-rate limit so that every
preset drives at the same top speed.
"""

from __future__ import annotations

import math

import numpy as np

from egonav.observation import Command

__all__ = ["pd_command"]

WAYPOINT_PERIOD_S = 0.25  # 1 / frame_rate of GNM's deployment (4 Hz)
_EPS = 1e-8


def pd_command(waypoint: np.ndarray, max_v_mps: float, max_w_radps: float, dt_s: float = WAYPOINT_PERIOD_S) -> Command:
    """(v, ω) toward a waypoint (x, y[, heading]) in the base frame (m, rad)."""
    wp = np.asarray(waypoint, dtype=float).ravel()
    if wp.size not in (2, 3) or not np.isfinite(wp).all():
        raise ValueError(f"waypoint must be finite (x, y) or (x, y, heading), got {wp.tolist()}")
    dx, dy = wp[0], wp[1]
    if abs(dx) < _EPS and abs(dy) < _EPS:
        v, w = 0.0, (math.remainder(wp[2], 2 * math.pi) / dt_s if wp.size == 3 else 0.0)
    elif abs(dx) < _EPS:
        v, w = 0.0, math.copysign(math.pi / (2 * dt_s), dy)
    else:
        v, w = dx / dt_s, math.atan(dy / dx) / dt_s
    return Command(float(np.clip(v, 0.0, max_v_mps)), float(np.clip(w, -max_w_radps, max_w_radps)))
