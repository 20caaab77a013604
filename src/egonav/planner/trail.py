"""The odometry trail: the ground the robot has just driven over, the one stretch behind it known to be free.

The camera looks forward, so the way back is known free only where the body has just passed. :class:`Trail`
keeps the odometry positions of the last ``trail_s`` seconds of forward driving and says how far the robot may
reverse straight from a pose while every point of the way back stays within ``tolerance_m`` of them and the body
stays ``clearance_m`` from every obstacle point the agent knows there (the frame's and all the obstacle memory holds):
the trail is the dead-reckoned way, up to ``tolerance_m`` beside the true one, and a robot cornered 5 cm from a
table's edge reversed into it on the trail alone. Backing away from a person (:mod:`egonav.planner.avoidance`)
and backing off when cornered (:class:`BackOff`) reverse only that far.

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

__all__ = ["BackOff", "Trail", "reverse_clearance_m"]


class Trail:
    """Odometry positions (m) after the cycles that drove forward, the last ``trail_s`` seconds of them."""

    def __init__(self, tolerance_m: float, clearance_m: float, trail_s: float = 10.0,
                 control_period_s: float = 0.2) -> None:
        self.tolerance_m, self.clearance_m = tolerance_m, clearance_m
        self._points: deque[np.ndarray] = deque(maxlen=max(2, int(round(trail_s / control_period_s))))

    def reset(self) -> None:
        self._points.clear()

    def drove(self, odom_T_base: Pose2D, v_mps: float) -> None:
        """Record the pose of a cycle that drove forward (``v_mps`` > 0); other cycles add nothing."""
        if v_mps > 0:
            self._points.append(np.array([odom_T_base.x, odom_T_base.y]))

    def room_behind_m(self, odom_T_base: Pose2D, limit_m: float, obstacles: np.ndarray) -> float:
        """How far (m, at most ``limit_m``) the robot at ``odom_T_base`` may reverse straight with every point of
        the way, checked every ``tolerance_m``, within ``tolerance_m`` of the trail, and its disc of radius
        ``clearance_m`` touching none of ``obstacles`` ((M, 2 or 3) base-frame points, m)."""
        limit_m = min(limit_m, reverse_clearance_m(obstacles, self.clearance_m))
        if limit_m <= 0 or len(self._points) < 2:
            return 0.0
        step = self.tolerance_m
        steps = np.minimum(np.arange(1, int(math.ceil(limit_m / step)) + 1) * step, limit_m)
        behind = np.array([odom_T_base.x, odom_T_base.y]) - steps[:, None] * [math.cos(odom_T_base.yaw),
                                                                              math.sin(odom_T_base.yaw)]
        on_trail = distance_to_polyline(behind, np.array(self._points)) <= step
        clear = int(np.argmin(on_trail)) if not on_trail.all() else len(steps)
        return float(steps[clear - 1]) if clear else 0.0


def reverse_clearance_m(points: np.ndarray, radius_m: float) -> float:
    """How far (m) a disc of ``radius_m`` at the base frame's origin may reverse straight (along −x) before it
    touches one of ``points`` ((M, 2 or 3), base frame); points at or ahead of the centre (x ≥ 0), which the
    reverse does not bring nearer, do not count (inf: nothing behind)."""
    p = np.asarray(points, dtype=float)[:, :2]
    behind = (p[:, 0] < 0.0) & (np.abs(p[:, 1]) < radius_m)
    if not behind.any():
        return math.inf
    gaps = -p[behind, 0] - np.sqrt(radius_m**2 - p[behind, 1] ** 2)
    return max(0.0, float(gaps.min()))


class BackOff:
    """When a cornered robot reverses (module docstring): per cycle, the planner's status in, a reverse speed out."""

    def __init__(self, config: PlannerConfig, trail: Trail, control_period_s: float) -> None:
        self.config, self.trail, self.dt = config, trail, control_period_s
        self.reset()

    def reset(self) -> None:
        self._returns = 0  # blocked right after a turn toward the waypoint, since the last free path
        self._last_status = ""
        self._from: Pose2D | None = None  # where the current back-off began

    def step(self, status: str, odom_T_base: Pose2D, obstacles: np.ndarray) -> float | None:
        """The speed (m/s, > 0) to reverse at this cycle, the planner having returned ``status`` with the robot at
        ``odom_T_base`` among ``obstacles`` (base-frame points, m); None: follow the plan. A back-off once begun
        goes on until ``back_off_m`` is reversed or the room behind ends (less than one cycle's reverse)."""
        c = self.config
        if self._from is None:
            returned = status == "blocked" and self._last_status == "turn"
            self._returns = 0 if status == "path" else self._returns + returned
            self._last_status = status
            if self._returns < c.corner_returns or c.back_off_m <= 0:
                return None
            self._from = odom_T_base
        backed_m = math.hypot(odom_T_base.x - self._from.x, odom_T_base.y - self._from.y)
        if self.trail.room_behind_m(odom_T_base, c.back_off_m - backed_m, obstacles) < c.back_off_speed_mps * self.dt:
            self.reset()
            return None
        return c.back_off_speed_mps
