"""The odometry trail: the ground the robot has just driven over, the one stretch behind it known to be free.

The camera looks forward, so the way back is known free only where the body has just passed. :class:`Trail`
keeps the odometry positions of the last ``trail_s`` seconds of forward driving and says how far the robot may
reverse straight from a pose while every point of the way back stays within ``tolerance_m`` of them. Backing
away from a person (:mod:`egonav.planner.avoidance`) and backing off when cornered (:class:`BackOff`) reverse
only that far.

Cornered: a robot standing within the path clearance of a door jamb or a table's edge finds every path toward
the waypoint blocked; it turns in place toward the more open side, which takes the waypoint out of the view,
turns back toward it, and finds the same paths blocked, for ever (a turn in place changes no distance to
anything). :class:`BackOff` counts, since the last free path, the cycles that found every path blocked right
after a turn toward the waypoint; at ``corner_returns`` it reverses ``back_off_m`` along the trail, and the
planner plans from there. An escape turn that opens a path (blocked, blocked, …, path) is no corner.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from egonav.geometry import Pose2D, distance_to_polyline
from egonav.planner import PlannerConfig

__all__ = ["BackOff", "Trail"]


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


class BackOff:
    """When a cornered robot reverses (module docstring): per cycle, the planner's status in, a reverse speed out."""

    def __init__(self, config: PlannerConfig, trail: Trail, control_period_s: float) -> None:
        self.config, self.trail, self.dt = config, trail, control_period_s
        self.reset()

    def reset(self) -> None:
        self._returns = 0  # blocked right after a turn toward the waypoint, since the last free path
        self._last_status = ""
        self._from: Pose2D | None = None  # where the current back-off began

    def step(self, status: str, odom_T_base: Pose2D) -> float | None:
        """The speed (m/s, > 0) to reverse at this cycle, the planner having returned ``status`` with the robot at
        ``odom_T_base``; None: follow the plan. A back-off once begun goes on until ``back_off_m`` is reversed or
        the trail ends (the room left is less than one cycle's reverse)."""
        c = self.config
        if self._from is None:
            returned = status == "blocked" and self._last_status == "turn"
            self._returns = 0 if status == "path" else self._returns + returned
            self._last_status = status
            if self._returns < c.corner_returns or c.back_off_m <= 0:
                return None
            self._from = odom_T_base
        backed_m = math.hypot(odom_T_base.x - self._from.x, odom_T_base.y - self._from.y)
        if self.trail.room_behind_m(odom_T_base, c.back_off_m - backed_m) < c.back_off_speed_mps * self.dt:
            self.reset()
            return None
        return c.back_off_speed_mps
