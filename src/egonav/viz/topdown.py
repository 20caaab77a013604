"""Top-down figures of a scene: obstacles by class, free space, a path, map nodes and edges."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.sim.freespace import FreeSpace
from egonav.sim.scene import Scene, Semantic
from egonav.topomap import TopoMap

__all__ = ["CLASS_COLOURS", "depth_image", "label_image", "save_topdown"]

CLASS_COLOURS = {
    Semantic.NONE: (0, 0, 0), Semantic.FLOOR: (200, 200, 190), Semantic.WALL: (70, 70, 80),
    Semantic.DOOR: (150, 100, 50), Semantic.FURNITURE: (60, 110, 180), Semantic.CLUTTER: (230, 140, 40),
    Semantic.CEILING: (235, 235, 245), Semantic.PERSON: (200, 50, 50),
}


def label_image(labels: np.ndarray) -> np.ndarray:
    """H×W Semantic labels → H×W×3 uint8 colours."""
    lut = np.zeros((256, 3), dtype=np.uint8)
    for cls, colour in CLASS_COLOURS.items():
        lut[int(cls)] = colour
    return lut[labels]


def depth_image(depth: np.ndarray, max_depth_m: float) -> np.ndarray:
    """H×W depth (m, NaN invalid) → H×W×3 uint8: near bright, far dark, invalid black."""
    scaled = np.clip(1.0 - np.nan_to_num(depth, nan=max_depth_m) / max_depth_m, 0.0, 1.0)
    grey = (scaled * 255).astype(np.uint8)
    return np.stack([grey, grey, grey], axis=-1)


def save_topdown(path: Path, scene: Scene, free: FreeSpace, *, tour: np.ndarray | None = None,
                 topomap: TopoMap | None = None, title: str = "", overlay=None) -> None:
    """Write a PNG: free space (white), inflated margin (grey), boxes by class, tour, nodes and edges."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    width_m, height_m = free.grid.rows * free.grid.resolution_m, free.grid.cols * free.grid.resolution_m
    fig, ax = plt.subplots(figsize=(8, max(3.0, 8 * height_m / width_m)))
    g = free.grid
    shade = np.where(free.free, 1.0, np.where(free.occupied, 0.55, 0.8))
    ax.imshow(shade.T, origin="lower", cmap="gray", vmin=0, vmax=1,
              extent=(g.x_min, g.x_min + g.rows * g.resolution_m, g.y_min, g.y_min + g.cols * g.resolution_m))
    for box in scene.boxes:
        if box.semantic in (Semantic.FLOOR, Semantic.CEILING):
            continue
        c, s = np.cos(box.yaw), np.sin(box.yaw)
        hx, hy = box.half[:2]
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]]) + box.centre[:2]
        ax.add_patch(Polygon(corners, closed=True, color=np.array(CLASS_COLOURS[box.semantic]) / 255, lw=0))
    if tour is not None:
        ax.plot(tour[:, 0], tour[:, 1], "-", color="tab:green", lw=1, label="collection tour")
    if topomap is not None:
        xy = topomap.poses[:, :2]
        for a, b in topomap.edges:
            ax.plot(*xy[[a, b]].T, "-", color="tab:purple", lw=0.6)
        multi = np.bincount(topomap.view_node, minlength=topomap.num_nodes) > 1
        ax.plot(*xy[~multi].T, ".", color="tab:purple", ms=3, label=f"map nodes ({topomap.num_nodes})")
        ax.plot(*xy[multi].T, "o", color="tab:red", ms=4, label="merged nodes (several views)")
    if overlay is not None:
        overlay(ax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{scene.family} seed {scene.seed}")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
