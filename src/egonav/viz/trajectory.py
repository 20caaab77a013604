"""Top-down trajectory plot of an episode: map nodes, Γ, the driven path, collisions, start and goal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.sim.freespace import FreeSpace
from egonav.sim.scene import Scene
from egonav.topomap import TopoMap
from egonav.viz.topdown import save_topdown

__all__ = ["save_trajectory_plot"]


def save_trajectory_plot(path: Path, scene: Scene, free: FreeSpace, topomap: TopoMap, route: np.ndarray,
                         driven: np.ndarray, collisions: np.ndarray, goal_xy: np.ndarray, title: str, *,
                         failure_xy=None) -> None:
    """driven: (K, 2) world positions; collisions: (C, 2); route: node ids of Γ; failure_xy: where a failed
    episode went wrong (egonav.bench.attribution), marked with a ring."""
    import matplotlib

    matplotlib.use("Agg")

    def overlay(ax):
        xy = topomap.poses[route, :2]
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:orange", lw=3, alpha=0.6, label="Γ (planned route)")
        ax.plot(driven[:, 0], driven[:, 1], "-", color="tab:blue", lw=1.5, label="driven")
        ax.plot(*driven[0], "s", color="tab:blue", ms=7, label="start")
        ax.plot(*goal_xy, "*", color="gold", mec="k", ms=16, label="goal")
        if len(collisions):
            ax.plot(collisions[:, 0], collisions[:, 1], "x", color="red", ms=10, mew=2, label="collision")
        if failure_xy is not None:
            ax.plot(*failure_xy, "o", mfc="none", mec="magenta", ms=18, mew=2.5, label="went wrong here")

    save_topdown(path, scene, free, topomap=topomap, title=title, overlay=overlay)
