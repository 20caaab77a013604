"""Why an episode failed, from its trajectory and stop: one cause of a fixed vocabulary per failed episode.

The causes, checked in this order (the first that applies):

| cause | the episode |
|---|---|
| ``collision-static`` | touched a wall or furniture |
| ``collision-person`` | drove into a person (moving toward them) |
| ``collision-by-person`` | a person walked into the robot while it stood still or moved away |
| ``localization-lost`` | ended with "recovery failed: localization lost" |
| ``blocked`` | ended "stuck": every path blocked, or waiting for a person longer than ``avoidance.wait_timeout_s`` |
| ``false-arrival`` | the agent stopped at what it took for the goal, farther than the success radius |
| ``wandered`` | reached the step limit after leaving the route's corridor (``CORRIDOR_M`` from Γ) |
| ``stalled`` | reached the step limit without progress along the geodesic for the last ``STALL_S`` |
| ``step-limit`` | reached the step limit otherwise (slow progress) |

Each cause comes with the world point where it went wrong (the collision, the stop, the first exit from
the corridor, the start of the stall, the last position before recovery gave up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egonav.geometry import distance_to_polyline

__all__ = ["CORRIDOR_M", "FAILURE_CAUSES", "STALL_PROGRESS_M", "STALL_S", "Failure", "attribute_failure",
           "distance_to_polyline"]

CORRIDOR_M = 1.5  # farther than this from Γ is off the route (a room's width beside a corridor)
STALL_S = 20.0
STALL_PROGRESS_M = 0.5  # less progress than this along the geodesic in STALL_S is no progress
FAILURE_CAUSES = ("collision-static", "collision-person", "collision-by-person", "localization-lost", "blocked", "false-arrival",
                  "wandered", "stalled", "step-limit")


@dataclass(frozen=True)
class Failure:
    """A failed episode's cause (one of FAILURE_CAUSES) and where it went wrong (world x, y in m)."""

    cause: str
    where_xy: tuple[float, float]


def attribute_failure(*, stop_reason: str, collision_kinds: list[str], collision_xy: list, trajectory: np.ndarray,
                      geodesic_to_goal_m: np.ndarray, route_xy: np.ndarray, final_distance_m: float,
                      success_radius_m: float, control_period_s: float) -> Failure:
    """The cause of a failed episode. ``trajectory``: (K, 2) positions per step (m); ``geodesic_to_goal_m``:
    (K,) free-space distance to the goal at each; ``route_xy``: the planned route's node positions."""
    trajectory = np.asarray(trajectory, float).reshape(-1, 2)
    last = tuple(map(float, trajectory[-1]))
    if collision_kinds:
        return Failure(f"collision-{collision_kinds[0]}", tuple(map(float, collision_xy[0])))
    if stop_reason.startswith("recovery failed"):
        return Failure("localization-lost", last)
    if stop_reason.startswith("stuck"):
        return Failure("blocked", last)
    if stop_reason != "step limit":
        if final_distance_m > success_radius_m:
            return Failure("false-arrival", last)
        raise ValueError(f"stop {stop_reason!r} within the success radius is a success, not a failure")
    off = np.flatnonzero(distance_to_polyline(trajectory, route_xy) > CORRIDOR_M)
    if len(off):
        return Failure("wandered", tuple(map(float, trajectory[off[0]])))
    window = max(int(round(STALL_S / control_period_s)), 1)
    geodesic = np.asarray(geodesic_to_goal_m, float)
    if len(geodesic) > window:
        best_before = np.minimum.accumulate(geodesic)[-window - 1]
        if best_before - geodesic[-window:].min() < STALL_PROGRESS_M:
            return Failure("stalled", tuple(map(float, trajectory[-window - 1])))
    return Failure("step-limit", last)
