"""The segmenter protocol: RGB-D in, traversable mask and confidence out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Segmentation", "Segmenter", "check_rgbd"]


class Segmentation:
    """traversable: H×W bool; confidence: H×W float32 in [0, 1], the estimated P(traversable) (0 where
    depth is invalid for geometric segmenters); classes: H×W class map where the backend has classes."""

    __slots__ = ("classes", "confidence", "traversable")

    def __init__(self, traversable: np.ndarray, confidence: np.ndarray, classes: np.ndarray | None = None) -> None:
        self.traversable, self.confidence, self.classes = traversable, confidence, classes


@runtime_checkable
class Segmenter(Protocol):
    name: str

    def segment(self, rgb: np.ndarray, depth: np.ndarray) -> Segmentation:
        ...


def check_rgbd(rgb: np.ndarray, depth: np.ndarray) -> None:
    """Raise ValueError naming the problem unless rgb is H×W×3 uint8 and depth H×W float metres."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be an H×W×3 uint8 array, got {getattr(rgb, 'shape', None)} {getattr(rgb, 'dtype', '')}")
    if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2] or not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth must be an H×W float array of metres matching rgb {rgb.shape[:2]}, "
                         f"got {getattr(depth, 'shape', None)} {getattr(depth, 'dtype', '')}")
