"""The odometry trail: the ground the robot has just driven over, the one stretch behind it known to be free.

The camera looks forward, so the way back is known free only where the body has just passed. :class:`Trail`
keeps the odometry positions of the last ``trail_s`` seconds of forward driving and says how far the robot may
reverse straight from a pose while every point of the way back stays within ``tolerance_m`` of them. Backing
away from a person (:mod:`egonav.planner.avoidance`) and backing off when cornered (the agent) reverse only
that far.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from egonav.geometry import Pose2D, distance_to_polyline

__all__ = ["Trail"]


class Trail:
    """Odometry positions (m) after the cycles that drove forward, the last ``trail_s`` seconds of them."""

    def __init__(self, tolerance_m: float, trail_s: float = 10.0, control_period_s: float = 0.2) -> None:
        self.tolerance_m = tolerance_m
        self._points: deque[np.ndarray] = deque(maxlen=max(2, int(round(trail_s / control_period_s))))

    def reset(self) -> None:
        self._points.clear()

    def drove(self, odom_T_base: Pose2D, v_mps: float) -> None:
        """Record the pose of a cycle that drove forward (``v_mps`` > 0); other cycles add nothing."""
        if v_mps > 0:
            self._points.append(np.array([odom_T_base.x, odom_T_base.y]))

    def room_behind_m(self, odom_T_base: Pose2D, limit_m: float) -> float:
        """How far (m, at most ``limit_m``) the robot at ``odom_T_base`` may reverse straight with every point of
        the way, checked every ``tolerance_m``, within ``tolerance_m`` of the trail."""
        if limit_m <= 0 or len(self._points) < 2:
            return 0.0
        step = self.tolerance_m
        steps = np.minimum(np.arange(1, int(math.ceil(limit_m / step)) + 1) * step, limit_m)
        behind = np.array([odom_T_base.x, odom_T_base.y]) - steps[:, None] * [math.cos(odom_T_base.yaw),
                                                                              math.sin(odom_T_base.yaw)]
        on_trail = distance_to_polyline(behind, np.array(self._points)) <= step
        clear = int(np.argmin(on_trail)) if not on_trail.all() else len(steps)
        return float(steps[clear - 1]) if clear else 0.0
