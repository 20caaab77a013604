"""A perfect segmenter for ablations: the simulator's per-pixel labels, floor = traversable."""

from __future__ import annotations

import numpy as np

from egonav.perception.base import Segmentation, check_rgbd
from egonav.sim.scene import TRAVERSABLE_CLASSES

__all__ = ["SimLabelSegmenter", "sim_label_segmenter"]


class SimLabelSegmenter:
    """Floor from the labels of the current frame (``Observation.labels``, passed as ``labels``)."""

    name = "sim-labels"
    needs_labels = True

    def reset(self) -> None:
        """Nothing to forget between episodes."""

    def segment(self, rgb: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None = None) -> Segmentation:
        check_rgbd(rgb, depth)
        if labels is None or labels.shape != depth.shape:
            raise ValueError("the sim-labels segmenter needs the simulator's labels of this frame (Observation.labels)")
        traversable = np.isin(labels, [int(c) for c in TRAVERSABLE_CLASSES]) & np.isfinite(depth)
        return Segmentation(traversable, traversable.astype(np.float32), labels)


def sim_label_segmenter(config=None, camera=None, mount=None) -> SimLabelSegmenter:
    """Registry factory of ``sim-labels`` (no settings)."""
    return SimLabelSegmenter()
