"""Top-down panel of one planning cycle: obstacle points, free and blocked paths, the chosen path, w*."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.planner.falco import PlanResult

__all__ = ["draw_plan", "save_planner_panel"]


def draw_plan(ax, points: np.ndarray, plan: PlanResult, waypoint: np.ndarray, hfov_deg: float) -> None:
    """Draw on a matplotlib axis, x forward up and y left to the left."""
    if plan.lookup is not None and plan.free is not None:
        samples = plan.lookup.samples
        shown = np.flatnonzero(plan.lookup.in_view)[::4]
        for p in shown:
            colour, alpha = ("tab:green", 0.25) if plan.free[p] else ("tab:red", 0.12)
            ax.plot(samples[p, :, 1], samples[p, :, 0], "-", color=colour, alpha=alpha, lw=0.6)
    if len(points):
        ax.plot(points[:, 1], points[:, 0], ".", color="k", ms=1.5, label="obstacle points")
    if len(plan.path):
        ax.plot(plan.path[:, 1], plan.path[:, 0], "-", color="tab:blue", lw=3, label=f"chosen ({plan.status})")
    ax.plot(waypoint[1], waypoint[0], "*", color="tab:orange", ms=14, label="w*")
    half = np.radians(hfov_deg / 2)
    for sign in (-1, 1):
        ax.plot([0, sign * 4 * np.sin(half)], [0, 4 * np.cos(half)], "--", color="grey", lw=0.8)
    ax.plot(0, 0, "^", color="k", ms=8)
    ax.set_xlim(3, -3)
    ax.set_ylim(-0.5, 4)
    ax.set_aspect("equal")
    ax.set_xlabel("y, left (m)")
    ax.set_ylabel("x, forward (m)")
    p = plan.params
    ax.set_title(f"S {p.scale:.2f}  N {p.tolerance}  R {p.horizon_m:.2f} m  V {p.speed_mps:.2f} m/s  "
                 f"levels {plan.levels}", fontsize=8)
    ax.legend(loc="upper right", fontsize=7)


def save_planner_panel(path: Path, points: np.ndarray, plan: PlanResult, waypoint: np.ndarray, hfov_deg: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    draw_plan(ax, points, plan, waypoint, hfov_deg)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
