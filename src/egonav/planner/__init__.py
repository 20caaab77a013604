"""Falco trajectory-library local planner, adaptive modulation and path follower (paper section III-D)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["ModulationConfig", "PlannerConfig"]


@dataclass(frozen=True)
class PlannerConfig(StageConfig):
    """Which planner executes the waypoint, and its default parameters S0, N0, R0, V0."""

    kind: str = param(
        "falco", doc="'falco': trajectory-library planner; 'direct': GNM's PD controller drives to the waypoint",
        source="DESIGN.md presets", choices=("falco", "direct"),
    )
    scale_s0: float = param(1.0, doc="S0, default trajectory scale (1 = library paths 3 m long)",
                            source="Falco code default pathScale 1.0", lo=0.05, hi=5.0)
    tolerance_n0: int = param(2, doc="N0, default collision tolerance: a path is blocked at N obstacle points",
                              source="Falco pointPerPathThre 2", lo=1, hi=1000)
    horizon_r0_m: float = param(3.0, doc="R0, default planning horizon (obstacles farther are ignored)", unit="m",
                                source="our choice (Falco adjacentRange 3.5, bounded by indoor depth range)",
                                lo=0.1, hi=50.0)
    speed_v0_mps: float = param(0.5, doc="V0, default maximum linear speed", unit="m/s",
                                source="our choice (LoCoBot-class robot)", lo=0.01, hi=5.0)
    max_yaw_rate_radps: float = param(1.0, doc="largest commanded angular speed", unit="rad/s",
                                      source="our choice (LoCoBot-class robot)", lo=0.01, hi=10.0)
    robot_radius_m: float = param(0.18, doc="footprint radius used for the path clearance", unit="m",
                                  source="DESIGN.md section 6 (LoCoBot-like)", lo=0.01, hi=2.0)
    clearance_margin_m: float = param(
        0.10, doc="margin at S = 1 added to the robot radius (scaled by S): points this close to a path block it",
        unit="m", source="our choice (Falco bakes 0.45 m × S into its table)", lo=0.0, hi=1.0)
    cell_m: float = param(0.05, doc="cell size of the path lookup and of the 3-D voxel grid of the cloud", unit="m",
                          source="Falco laserVoxelSize 0.05", lo=0.01, hi=0.5)
    cloud_stride: int = param(2, doc="every n-th depth row and column becomes a cloud point",
                              source="our choice (pixels 3.75 cm apart at 3 m, below the 5 cm voxel)", lo=1, hi=16)
    min_height_m: float = param(0.05, doc="cloud points at or below this height are floor", unit="m",
                                source="our choice (above depth noise on the floor)", lo=0.0, hi=1.0)
    max_height_m: float = param(1.0, doc="cloud points above this height are overhead and ignored", unit="m",
                                source="robot height + margin (LoCoBot 0.95 m)", lo=0.1, hi=5.0)
    fov_margin_deg: float = param(3.0, doc="paths must stay this far inside the camera's horizontal field of view",
                                  unit="deg", source="our choice", lo=0.0, hi=30.0)
    blind_range_m: float = param(0.35, doc="path samples nearer than this are exempt from the field-of-view test",
                                 unit="m", source="our choice (the footprint itself)", lo=0.0, hi=2.0)
    memory_s: float = param(10.0, doc="obstacle points that left the camera's view (beside, behind or below it) are "
                            "kept this long in the odometry frame and block paths like seen ones (0: the current "
                            "frame only, the paper's P_c^t)", unit="s",
                            source="our choice (Falco plans on an accumulated terrain map; a turn past a bed's "
                            "corner takes 6–8 s from the last sight of it)", lo=0.0, hi=120.0)
    memory_range_m: float = param(1.0, doc="remembered points farther than this from the robot are dropped: the memory "
                                  "keeps the body's surroundings, beyond them the frame decides", unit="m",
                                  source="our choice (the blind range 0.35 m plus the clearance 0.28 m at S = 1, "
                                  "rounded up)", lo=0.0, hi=50.0)
    memory_static_s: float = param(0.6, doc="a remembered point is recalled only where obstacle points were seen in its "
                                   "cell (odometry frame, cell_m) over at least this long: a walker's surface passes "
                                   "through a cell in less, a static obstacle's stays (0: every remembered point)",
                                   unit="s", source="our choice (measured: 90 % of the points walkers left beside "
                                   "the robot had spans below it, 17–24 % of the static ones; docs/planner.md)",
                                   lo=0.0, hi=60.0)
    goal_sigma_m: float = param(0.5, doc="width of the distance term of a path's goal likelihood", unit="m",
                                source="our choice (the paper's 'endpoints closer to w*')", lo=0.01, hi=10.0)
    direction_weight: float = param(0.02, doc="Falco's dirWeight: the direction factor is 0 at 50° off the goal",
                                    unit="1/deg", source="Falco dirWeight 0.02", lo=0.001, hi=1.0)
    hysteresis: float = param(0.2, doc="the group chosen last cycle scores this fraction higher (against flip-flopping)",
                              source="our choice (Falco has none)", lo=0.0, hi=5.0)
    turn_hysteresis_deg: float = param(15.0, doc="a turn in place toward a waypoint outside the view goes on until "
                                       "the waypoint is this far inside the view's limit (against turning toward it "
                                       "and away along a path by turns)", unit="deg", source="our choice",
                                       lo=0.0, hi=90.0)
    scale_step: float = param(0.25, doc="retraction: S shrinks by this per level", source="Falco pathScaleStep 0.25",
                              lo=0.01, hi=5.0)
    horizon_step_m: float = param(0.5, doc="retraction: R shrinks by this per level once S is at its floor",
                                  unit="m", source="Falco pathRangeStep 0.5", lo=0.05, hi=5.0)
    retract_min_scale: float = param(0.5, doc="retraction: smallest S", source="our choice (Falco minPathScale 0.75)",
                                     lo=0.05, hi=5.0)
    retract_min_horizon_m: float = param(0.5, doc="retraction: smallest R", unit="m",
                                         source="our choice (Falco minPathRange 1.0)", lo=0.05, hi=50.0)
    lookahead_m: float = param(0.5, doc="path follower look-ahead distance", unit="m",
                               source="Falco pathFollower lookAheadDis 0.5", lo=0.05, hi=5.0)
    yaw_rate_gain: float = param(2.0, doc="path follower: ω = gain × heading error", unit="1/s",
                                 source="our choice (Falco's 7.5 /s at 100 Hz is unstable at 5 Hz: gain × period < 1)",
                                 lo=0.1, hi=20.0)
    max_accel_mps2: float = param(0.5, doc="path follower acceleration limit", unit="m/s²",
                                  source="our choice (LoCoBot-class base)", lo=0.05, hi=10.0)
    slow_down_m: float = param(0.5, doc="path follower: speed falls linearly over this last part of the path", unit="m",
                               source="Falco slowDwnDisThre 0.85 (indoor set 0.3)", lo=0.0, hi=5.0)
    arrival_radius_m: float = param(0.1, doc="a waypoint nearer than this counts as reached (no path is planned)",
                                    unit="m", source="our choice (Falco stops within its goal tolerance)", lo=0.0, hi=2.0)
    escape_turn_deg: float = param(30.0, doc="with every path blocked, turn toward the more open side as if the "
                                   "waypoint were this far off the heading", unit="deg", source="our choice",
                                   lo=0.0, hi=180.0)
    corner_returns: int = param(2, doc="cornered: every path was blocked again, right after a turn back toward the "
                                "waypoint, this many times since the last free path (the escape turn loses the "
                                "waypoint from the view, the turn back finds the same paths blocked); the robot then "
                                "backs off", source="our choice (the blocked → turn → blocked cycle in front of a "
                                "door jamb or a table's edge, traced)", lo=1, hi=1000)
    back_off_m: float = param(0.3, doc="a cornered robot reverses this far, straight, over ground it has just driven "
                              "(0: never; the paper's planner has no reverse)", unit="m",
                              source="our choice (the clearance 0.28 m at S = 1, rounded up: room for a path to "
                              "leave what the robot stands within the clearance of)", lo=0.0, hi=2.0)
    back_off_speed_mps: float = param(0.15, doc="reverse speed while backing off", unit="m/s",
                                      source="our choice (V_min)", lo=0.01, hi=2.0)
    trail_tolerance_m: float = param(0.05, doc="reversing (backing off, or away from a person) only along the odometry "
                                     "trail: every point of the way back lies within this of it", unit="m",
                                     source="our choice (one cell_m; with 0.1 m, five cornered robots 4.5 cm from "
                                     "an unseen obstacle reversed into it; docs/planner.md)", lo=0.01, hi=1.0)
    stuck_timeout_s: float = param(5.0, doc="the agent stops (stuck) after every path has been blocked this long",
                                   unit="s", source="our choice (25 cycles at 5 Hz)", lo=0.0, hi=600.0)


@dataclass(frozen=True)
class ModulationConfig(StageConfig):
    """Adaptive modulation of S, N, R, V from g_c and g_δ (paper section III-D), with their bounds."""

    enabled: bool = param(True, doc="modulate S, N, R, V (off: fixed S0, N0, R0, V0)", source="DESIGN.md presets")
    scale_min: float = param(0.5, doc="S_min, trajectory scale at g_c = 1", source="our choice", lo=0.05, hi=5.0)
    tolerance_max: int = param(6, doc="N_max, collision tolerance at g_c = 1", source="our choice", lo=1, hi=1000)
    horizon_min_m: float = param(1.0, doc="R_min, planning horizon at g_δ = 1", unit="m", source="our choice",
                                 lo=0.1, hi=50.0)
    speed_min_mps: float = param(0.15, doc="V_min, speed at max(g_c, g_δ) = 1", unit="m/s", source="our choice",
                                 lo=0.0, hi=5.0)
    delta_ref_m: float = param(1.0, doc="δ_ref, correction magnitude at which g_δ saturates", unit="m",
                               source="our choice (4 candidate spacings; the paper publishes no value)",
                               lo=0.0, lo_open=True, hi=10.0)
