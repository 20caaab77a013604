"""The paper's Fig. 5-style debug panel of one step: current image with ŵ and w*, subgoal image, depth,
candidate paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera
from egonav.viz.planner_panel import draw_plan

__all__ = ["project_floor_point", "save_debug_panel"]


def project_floor_point(xy: np.ndarray, camera: PinholeCamera, mount: CameraMount) -> np.ndarray | None:
    """Pixel (u, v) of the floor point (x, y, 0) in the base frame, or None when it is behind the camera."""
    p_base = np.array([xy[0], xy[1], 0.0]) - mount.base_t_optical()
    p_opt = mount.base_R_optical().T @ p_base
    if p_opt[2] <= 0.05:
        return None
    return camera.project(p_opt[None])[0]


def save_debug_panel(path: Path, rgb: np.ndarray, depth: np.ndarray, subgoal_rgb: np.ndarray, camera: PinholeCamera,
                     mount: CameraMount, trace, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    axes[0].imshow(rgb)
    for wp, colour, label in ((trace.prediction.waypoint if trace.prediction else None, "tab:orange", "ŵ"),
                              (trace.refinement.w_star if trace.refinement else None, "tab:blue", "w*")):
        if wp is not None:
            uv = project_floor_point(wp, camera, mount)
            if uv is not None:
                axes[0].plot(*uv, "o", color=colour, ms=10, mec="w", label=label)
    axes[0].set_title("current view I_c (ŵ orange, w* blue)")
    axes[0].legend(loc="lower right", fontsize=7)
    axes[1].imshow(subgoal_rgb)
    axes[1].set_title(f"subgoal I_s (node {trace.subgoal_node})")
    axes[2].imshow(np.nan_to_num(depth, nan=0.0), cmap="viridis")
    axes[2].set_title("depth D_c")
    for ax in axes[:3]:
        ax.axis("off")
    if trace.plan is not None:
        waypoint = trace.refinement.w_star if trace.refinement else trace.prediction.waypoint
        draw_plan(axes[3], np.zeros((0, 3)), trace.plan, waypoint, np.degrees(camera.hfov_rad))
    else:
        axes[3].axis("off")
        axes[3].set_title(f"{trace.phase.value}: {trace.command}")
    fig.suptitle(title or f"t = {trace.time_s:.1f} s, phase {trace.phase.value}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
