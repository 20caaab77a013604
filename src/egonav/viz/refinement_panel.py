"""The paper's Fig. 4 panel for one step: RGB, traversable mask, skeleton, candidates by energy, ŵ and w*."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egonav.perception.base import Segmentation
from egonav.perception.birdseye import OBSTACLE, TRAVERSABLE, BirdsEyeGrid
from egonav.refinement import RefinementResult

__all__ = ["save_refinement_panel"]


def save_refinement_panel(path: Path, rgb: np.ndarray, segmentation: Segmentation, grid: BirdsEyeGrid,
                          result: RefinementResult, title: str = "") -> None:
    """Left: the image with the traversable mask. Right: the bird's-eye grid (traversable light, obstacles
    dark, unseen grey) with the skeleton, candidates coloured by total energy, ŵ (orange) and w* (blue)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_img, ax_grid) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1.1, 1]})
    overlay = rgb.astype(float).copy()
    overlay[segmentation.traversable] = 0.55 * overlay[segmentation.traversable] + 0.45 * np.array([40, 200, 90])
    ax_img.imshow(overlay.astype(np.uint8))
    ax_img.set_title("RGB + traversable (green)")
    ax_img.axis("off")
    spec = grid.spec
    shade = np.full(spec.shape, 0.75)
    shade[grid.state == TRAVERSABLE] = 1.0
    shade[grid.state == OBSTACLE] = 0.15
    # plot with x (forward) up and y (left) to the left, as seen from above behind the robot
    extent = (spec.y_min + spec.cols * spec.resolution_m, spec.y_min, spec.x_min, spec.x_min + spec.rows * spec.resolution_m)
    ax_grid.imshow(shade[:, ::-1], origin="lower", cmap="gray", vmin=0, vmax=1, extent=extent)  # +y on the left
    if result.skeleton is not None:
        sk = np.argwhere(result.skeleton)
        xy = spec.centre_of(sk)
        ax_grid.plot(xy[:, 1], xy[:, 0], ",", color="tab:purple")
    cand = result.candidates
    if len(cand) > 1:
        sc = ax_grid.scatter(cand[1:, 1], cand[1:, 0], c=result.total[1:], cmap="viridis_r", s=22, zorder=3)
        fig.colorbar(sc, ax=ax_grid, label="energy E")
    ax_grid.plot(cand[0, 1], cand[0, 0], "o", color="tab:orange", ms=9, label="ŵ (predicted)", zorder=4)
    ax_grid.plot(result.w_star[1], result.w_star[0], "*", color="tab:blue", ms=15, label="w* (selected)", zorder=5)
    ax_grid.plot(0, 0, "^", color="k", ms=8, label="robot")
    ax_grid.set_xlim(extent[0], extent[1])
    ax_grid.set_xlabel("y, left (m)")
    ax_grid.set_ylabel("x, forward (m)")
    status = result.reason or ("kept ŵ" if result.kept_prediction else f"moved by δ = {result.delta_m:.2f} m")
    ax_grid.set_title(f"bird's-eye grid: {status}", fontsize=9)
    ax_grid.legend(loc="upper right", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
