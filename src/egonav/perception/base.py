"""The segmenter protocol: RGB-D in, traversable mask and confidence out."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from PIL import Image

__all__ = ["Segmentation", "Segmenter", "check_rgbd", "imagenet_normalise", "resize_rgbd", "segmentation_from_logits"]

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


class Segmentation:
    """traversable: H×W bool; confidence: H×W float32 in [0, 1], the estimated P(traversable) (0 where
    depth is invalid for geometric segmenters); classes: H×W class map where the backend has classes."""

    __slots__ = ("classes", "confidence", "traversable")

    def __init__(self, traversable: np.ndarray, confidence: np.ndarray, classes: np.ndarray | None = None) -> None:
        self.traversable, self.confidence, self.classes = traversable, confidence, classes


@runtime_checkable
class Segmenter(Protocol):
    """Traversable floor of one RGB-D frame. ``labels`` are the simulator's per-pixel classes when the
    observation has them (only segmenters that read ground truth use them; such a segmenter says so with a
    class attribute ``needs_labels = True``, and the benchmark renders labels only for those)."""

    name: str

    def reset(self) -> None:
        """Forget per-episode state (reseed any sampling)."""
        ...

    def segment(self, rgb: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None = None) -> Segmentation:
        """H×W×3 uint8 RGB and H×W float32 depth (m, NaN invalid) → mask and confidence at the frame's size."""
        ...


def check_rgbd(rgb: np.ndarray, depth: np.ndarray) -> None:
    """Raise ValueError naming the problem unless rgb is H×W×3 uint8 and depth H×W float metres."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be an H×W×3 uint8 array, got {getattr(rgb, 'shape', None)} {getattr(rgb, 'dtype', '')}")
    if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2] or not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth must be an H×W float array of metres matching rgb {rgb.shape[:2]}, "
                         f"got {getattr(depth, 'shape', None)} {getattr(depth, 'dtype', '')}")


def resize_rgbd(rgb: np.ndarray, depth: np.ndarray, size_wh: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A frame at a network's input size: RGB bilinear (uint8), depth nearest (float32 metres, NaN and
    inf set to 0 = invalid)."""
    clean = np.nan_to_num(depth.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if (rgb.shape[1], rgb.shape[0]) == tuple(size_wh):
        return rgb, clean
    return (np.asarray(Image.fromarray(rgb).resize(size_wh, Image.BILINEAR)),
            np.asarray(Image.fromarray(clean, mode="F").resize(size_wh, Image.NEAREST), dtype=np.float32))


def imagenet_normalise(rgb: np.ndarray) -> np.ndarray:
    """H×W×3 uint8 → (1, 3, H, W) float32: /255, ImageNet mean/std per channel position."""
    return (((rgb.astype(np.float32) / 255.0) - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)[None].copy()


def segmentation_from_logits(logits: np.ndarray, size_hw: tuple[int, int], traversable_classes: np.ndarray,
                             threshold: float = 0.5) -> Segmentation:
    """Class logits (C, h, w) → Segmentation at ``size_hw``: bilinear upsampling (pixel centres aligned),
    softmax, confidence = summed probability of the traversable classes, mask = confidence ≥ threshold."""
    if traversable_classes.max(initial=0) >= logits.shape[0]:
        raise ValueError(f"traversable class {traversable_classes.max()} is outside the model's {logits.shape[0]} classes")
    h, w = size_hw
    if logits.shape[1:] != (h, w):
        logits = np.stack([np.asarray(Image.fromarray(c.astype(np.float32), mode="F").resize((w, h), Image.BILINEAR))
                           for c in logits])
    prob = np.exp(logits - logits.max(axis=0, keepdims=True))
    prob /= prob.sum(axis=0, keepdims=True)
    confidence = prob[traversable_classes].sum(axis=0).astype(np.float32)
    return Segmentation(confidence >= threshold, confidence, logits.argmax(axis=0).astype(np.int64))
