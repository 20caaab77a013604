"""Path follower: the planned path → (v, ω) with look-ahead, heading gain, speed and acceleration limits.

The look-ahead point is the first path point at least ``lookahead_m`` away (the last one otherwise);
ω = gain × heading error, clipped to the yaw-rate limit; the target speed is V × max(0, cos err)²
(turning before driving, smoothly; the reference only accelerates within 5.7°), reduced linearly over
the last ``slow_down_m`` of the path where the path ends at a place to stop (toward the goal, a recovery target),
and reached at most ``max_accel`` per second. A waypoint predicted afresh every cycle moves on with the
robot, so the robot never reaches it and does not slow for it: slowing for it held the shipped predictor,
whose waypoints lie 0.1–0.5 m ahead, at a third of the modulated speed (docs/planner.md). Status 'turn' turns
in place toward the waypoint and 'blocked' toward the more open side, once the robot has stopped: while v
decays within the acceleration limit it brakes along the arc it drove last (the path checked last cycle;
turning while still rolling sweeps the body sideways over space no path check covered); 'wait' (a person
in the way), 'arrived', 'invalid' or an empty path stop (v decays, ω = 0).
:meth:`PathFollower.back` reverses straight (backing away from a person, backing off when cornered).
"""

from __future__ import annotations

import math

import numpy as np

from egonav.observation import Command
from egonav.planner import PlannerConfig
from egonav.planner.falco import PlanResult

__all__ = ["PathFollower"]

class PathFollower:
    """Keeps the last commanded speed for the acceleration limit."""

    def __init__(self, config: PlannerConfig, control_period_s: float) -> None:
        self.config, self.dt = config, control_period_s
        self.v = 0.0
        self.curvature = 0.0  # 1/m, of the last command that moved the robot

    def reset(self) -> None:
        self.v = 0.0
        self.curvature = 0.0

    def sent(self, command: Command) -> None:
        """The robot was sent ``command`` by another controller (a recovery, the arrival's search turn): ramps and
        braking start from it."""
        self.v = float(command.v_mps)
        self._moving(command)

    def _moving(self, command: Command) -> Command:
        """``command``, remembering its curvature for a later braking arc."""
        if abs(command.v_mps) > 1e-9:
            self.curvature = command.omega_radps / command.v_mps
        return command

    def _ramp(self, target: float) -> float:
        step = self.config.max_accel_mps2 * self.dt
        self.v = float(np.clip(target, self.v - step, self.v + step))
        return self.v

    def back(self, speed_mps: float) -> Command:
        """Reverse straight at ``speed_mps`` (reached within the acceleration limit)."""
        return self._moving(Command(self._ramp(-abs(speed_mps)), 0.0))

    def command(self, plan: PlanResult, waypoint: np.ndarray, *, stop_at_end: bool = True) -> Command:
        """(v, ω) along ``plan`` toward ``waypoint`` (base frame, m); ``stop_at_end``: the path ends where the
        robot must stop (slow down over its last ``slow_down_m``), False for a waypoint predicted again every
        cycle."""
        c = self.config
        bearing = math.atan2(float(waypoint[1]), float(waypoint[0])) if np.isfinite(waypoint[:2]).all() else 0.0
        if plan.status == "blocked":
            bearing = plan.escape_sign * math.radians(c.escape_turn_deg)  # the way ahead is shut: turn to the more open side
        if plan.status in ("turn", "blocked"):  # a disc turning in place sweeps no new space: safe once stopped
            v = self._ramp(0.0)
            if abs(v) > 1e-9:
                return Command(v, float(np.clip(self.curvature * v, -c.max_yaw_rate_radps, c.max_yaw_rate_radps)))
            return Command(0.0, float(np.clip(c.yaw_rate_gain * bearing, -c.max_yaw_rate_radps, c.max_yaw_rate_radps)))
        if plan.status != "path" or len(plan.path) < 2:
            return Command(self._ramp(0.0), 0.0)
        path = plan.path
        dist = np.hypot(path[:, 0], path[:, 1])
        ahead = np.flatnonzero(dist >= c.lookahead_m)
        target = path[ahead[0]] if len(ahead) else path[-1]
        err = math.atan2(float(target[1]), float(target[0]))
        omega = float(np.clip(c.yaw_rate_gain * err, -c.max_yaw_rate_radps, c.max_yaw_rate_radps))
        remaining = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        slow = min(1.0, remaining / c.slow_down_m) if stop_at_end and c.slow_down_m > 0 else 1.0
        speed = plan.params.speed_mps * max(0.0, math.cos(err)) ** 2 * slow
        return self._moving(Command(self._ramp(speed), omega))
