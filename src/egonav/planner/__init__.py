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
    delta_ref_m: float = param(0.5, doc="δ_ref, correction magnitude at which g_δ saturates", unit="m",
                               source="our choice (2 candidate spacings)", lo=0.0, lo_open=True, hi=10.0)
