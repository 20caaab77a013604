"""Adaptive planner modulation (paper section III-D).

g_c = clamp(1 − d(w*) / d_safe, 0, 1),  g_δ = clamp(δ / δ_ref, 0, 1),
S = S0 − g_c (S0 − S_min),  N = N0 + g_c (N_max − N0),
R = R0 − g_δ (R0 − R_min),  V = V0 − max(g_c, g_δ) (V0 − V_min).

N counts points, so it is rounded to the nearest integer. Without modulation (or with an unknown
clearance, e.g. when refinement did not run) the defaults S0, N0, R0, V0 are used.
"""

from __future__ import annotations

import math

import numpy as np

from egonav.planner import ModulationConfig, PlannerConfig
from egonav.planner.falco import PlannerParams

__all__ = ["default_params", "modulate", "modulation_factors"]


def default_params(planner: PlannerConfig) -> PlannerParams:
    return PlannerParams(planner.scale_s0, planner.tolerance_n0, planner.horizon_r0_m, planner.speed_v0_mps)


def modulation_factors(clearance_m: float, delta_m: float, d_safe_m: float, delta_ref_m: float) -> tuple[float, float]:
    """(g_c, g_δ), each in [0, 1]."""
    g_c = float(np.clip(1.0 - clearance_m / d_safe_m, 0.0, 1.0))
    g_d = float(np.clip(delta_m / delta_ref_m, 0.0, 1.0))
    return g_c, g_d


def modulate(clearance_m: float, delta_m: float, d_safe_m: float, planner: PlannerConfig,
             modulation: ModulationConfig) -> tuple[PlannerParams, float, float]:
    """(S, N, R, V) and (g_c, g_δ) from the clearance d(w*) and the correction δ (metres)."""
    if not modulation.enabled or not (math.isfinite(clearance_m) and math.isfinite(delta_m)):
        return default_params(planner), 0.0, 0.0
    g_c, g_d = modulation_factors(clearance_m, delta_m, d_safe_m, modulation.delta_ref_m)
    p, m = planner, modulation
    params = PlannerParams(
        scale=p.scale_s0 - g_c * (p.scale_s0 - m.scale_min),
        tolerance=int(round(p.tolerance_n0 + g_c * (m.tolerance_max - p.tolerance_n0))),
        horizon_m=p.horizon_r0_m - g_d * (p.horizon_r0_m - m.horizon_min_m),
        speed_mps=p.speed_v0_mps - max(g_c, g_d) * (p.speed_v0_mps - m.speed_min_mps),
    )
    return params, g_c, g_d
