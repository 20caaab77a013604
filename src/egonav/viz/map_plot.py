"""A drawing of any map: nodes, edges, merged revisits, headings and a few thumbnails (``egonav map show``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.topomap import TopoMap

__all__ = ["save_map_plot"]


def thumbnail_nodes(topomap: TopoMap, count: int) -> list[int]:
    """``count`` nodes spread over the map: the first node, then each the farthest (m) from those chosen."""
    xy = topomap.poses[:, :2]
    chosen = [0]
    nearest = np.linalg.norm(xy - xy[0], axis=1)
    while len(chosen) < min(count, topomap.num_nodes):
        node = int(np.argmax(nearest))
        chosen.append(node)
        nearest = np.minimum(nearest, np.linalg.norm(xy - xy[node], axis=1))
    return chosen


def save_map_plot(path: Path, topomap: TopoMap, *, title: str = "", thumbnails: int = 6) -> None:
    """Write a PNG of the map (world frame, metres): edges, nodes (merged revisits, i.e. nodes with views of
    more than one pass, in orange), each node's heading, node numbers every tenth node, and the first view of
    ``thumbnails`` nodes spread over the map, joined to where they lie."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xy = topomap.poses[:, :2]
    views = np.bincount(topomap.view_node, minlength=topomap.num_nodes)
    merged = views > 1
    extent = np.maximum(np.ptp(xy, axis=0), 1.0)
    span = extent.max()
    width_in = 11.0
    thumb_w = 0.14  # of the figure's width; thumbnails in two columns right of the map
    thumb_h_in = thumb_w * width_in * 0.75
    height_in = max(0.62 * width_in * extent[1] / extent[0] + 1.2, 3 * (thumb_h_in + 0.3) + 0.6)
    fig = plt.figure(figsize=(width_in, height_in))
    ax = fig.add_axes((0.06, 0.8 / height_in, 0.62, 1.0 - 1.3 / height_in))
    for a, b in topomap.edges:
        ax.plot(*xy[[a, b]].T, "-", color="0.6", lw=1, zorder=1)
    ax.scatter(*xy[~merged].T, s=14, color="tab:blue", zorder=2, label=f"node ({int((~merged).sum())})")
    ax.scatter(*xy[merged].T, s=22, color="tab:orange", zorder=3, label=f"merged revisit ({int(merged.sum())})")
    arrow = 0.04 * span
    yaw = topomap.poses[:, 2]
    ax.quiver(xy[:, 0], xy[:, 1], arrow * np.cos(yaw), arrow * np.sin(yaw), angles="xy", scale_units="xy", scale=1,
              width=0.002, color="tab:blue", alpha=0.5, zorder=2)
    for node in range(0, topomap.num_nodes, 10):
        ax.annotate(str(node), xy[node], fontsize=6, xytext=(3, 3), textcoords="offset points")
    chosen = thumbnail_nodes(topomap, thumbnails)
    for k, node in enumerate(chosen):
        row_h = (thumb_h_in + 0.3) / height_in
        inset = fig.add_axes((0.70 + 0.15 * (k % 2), 1.0 - 0.4 / height_in - row_h * (k // 2 + 1), thumb_w,
                              thumb_h_in / height_in))
        inset.imshow(topomap.views[topomap.views_of(node)[0]].rgb)
        inset.set_title(f"node {node}", fontsize=7)
        inset.axis("off")
        ax.annotate(chr(ord("A") + k), xy[node], fontsize=9, weight="bold", color="tab:red")
        inset.text(0.02, 0.9, chr(ord("A") + k), transform=inset.transAxes, fontsize=9, weight="bold", color="tab:red")
    components = len(np.unique(topomap.components()))
    ax.set_title(title or f"{topomap.num_nodes} nodes, {topomap.num_edges} edges, {len(topomap.views)} views, "
                 f"{components} component(s)", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=7)
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
