"""What one control cycle computed (:class:`StepTrace`), the stage names and the agent's phases.

The benchmark, the report and the figures read traces through this module alone, without the agent.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from egonav.localization import TrackStep
    from egonav.localization.arrival import ArrivalStep
    from egonav.observation import Command
    from egonav.perception.base import Segmentation
    from egonav.perception.birdseye import BirdsEyeGrid
    from egonav.planner.avoidance import People
    from egonav.planner.falco import PlannerParams, PlanResult
    from egonav.prediction.base import WaypointPrediction
    from egonav.refinement import RefinementResult

__all__ = ["STAGES", "Phase", "StepTrace"]

STAGES = ("localization", "prediction", "perception", "refinement", "planning")
"""The pipeline stages whose wall time a trace records, in the order they run."""


class Phase(Enum):
    """What the agent is doing: following Γ, holding still for its sensors, or one of the recovery phases."""

    TRACKING = "tracking"
    HOLDING = "holding"
    BACKTRACKING = "backtracking"
    RELOCALIZING = "relocalizing"
    FAILED = "failed"


@dataclass(frozen=True, eq=False)
class StepTrace:
    """Everything one cycle computed. ``stage_ms`` holds the wall time (ms) of each stage that ran;
    ``segmentation`` and ``grid`` are the perception results the refinement used (None when it did not run);
    ``people``: the tracked people the planner avoided (base frame; None without ``avoidance.enabled``);
    ``hold_reason`` says why the agent holds still (phase HOLDING) for its sensors; ``arrival``: the arrival
    check's step on cycles at the goal node (stop, home, search or lost, with its registration)."""

    time_s: float
    phase: Phase
    command: Command
    track: TrackStep | None = None
    subgoal_node: int | None = None
    prediction: WaypointPrediction | None = None
    segmentation: Segmentation | None = None
    grid: BirdsEyeGrid | None = None
    refinement: RefinementResult | None = None
    params: PlannerParams | None = None
    g_c: float = 0.0
    g_delta: float = 0.0
    plan: PlanResult | None = None
    people: People | None = None
    stage_ms: dict[str, float] = field(default_factory=dict)
    done: bool = False
    stop_reason: str | None = None
    hold_reason: str | None = None
    arrival: ArrivalStep | None = None
