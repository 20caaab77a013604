"""A perfect segmenter for ablations: the simulator's per-pixel labels, floor = traversable."""

from __future__ import annotations

import numpy as np

from egonav.perception.base import Segmentation, check_rgbd
from egonav.sim.scene import TRAVERSABLE_CLASSES

__all__ = ["SimLabelSegmenter"]


class SimLabelSegmenter:
    """Needs the labels of the current frame (``Observation.labels``), set with :meth:`set_labels`."""

    name = "sim-labels"

    def __init__(self) -> None:
        self._labels: np.ndarray | None = None

    def set_labels(self, labels: np.ndarray | None) -> None:
        self._labels = labels

    def segment(self, rgb: np.ndarray, depth: np.ndarray) -> Segmentation:
        check_rgbd(rgb, depth)
        if self._labels is None or self._labels.shape != depth.shape:
            raise ValueError("the sim-labels segmenter needs the simulator's labels of this frame (Observation.labels)")
        traversable = np.isin(self._labels, [int(c) for c in TRAVERSABLE_CLASSES]) & np.isfinite(depth)
        return Segmentation(traversable, traversable.astype(np.float32), self._labels)
