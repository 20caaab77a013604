"""A user's segmentation model through onnxruntime: ``(rgb, depth) → class logits`` plus a class → traversable map.

The model takes ``rgb`` (1, 3, H, W) float32 (RGB order, ImageNet-normalised) and/or ``depth`` (1, 1, H, W)
float32 metres (invalid = 0), by those input names, at the model's own input size (read from the file when static, else the
frame size), and returns logits (1, C, h, w); they are upsampled bilinearly to the frame size. Confidence
= the summed softmax probability of the traversable classes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from egonav.onnx_io import ort_session
from egonav.perception.base import Segmentation, check_rgbd, imagenet_normalise, resize_rgbd, segmentation_from_logits

if TYPE_CHECKING:
    from egonav.perception import PerceptionConfig

__all__ = ["OnnxSegmenter", "onnx_segmenter"]


class OnnxSegmenter:
    name = "onnx"

    def __init__(self, path: str | Path, traversable_classes: Sequence[int], threads: int | None = None) -> None:
        self.session = ort_session(path, threads)
        self.inputs = [i.name for i in self.session.get_inputs()]
        if not self.inputs or not set(self.inputs) <= {"rgb", "depth"}:
            raise ValueError(f"{path}: the model's inputs are {self.inputs}; expected 'rgb' and/or 'depth'")
        shape = self.session.get_inputs()[0].shape
        self.input_size = (shape[3], shape[2]) if all(isinstance(d, int) for d in shape[2:]) else None
        self.traversable_classes = np.asarray(list(traversable_classes), dtype=np.int64)
        self.threshold = 0.5

    def reset(self) -> None:
        """Nothing to forget between episodes."""

    def segment(self, rgb: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None = None) -> Segmentation:
        check_rgbd(rgb, depth)
        h, w = depth.shape
        size = self.input_size or (w, h)
        rgb_in, depth_in = resize_rgbd(rgb, depth, size)
        feeds = {"rgb": imagenet_normalise(rgb_in), "depth": depth_in[None, None]}
        logits = self.session.run(None, {name: feeds[name] for name in self.inputs})[0][0]
        return segmentation_from_logits(logits, (h, w), self.traversable_classes, self.threshold)


def onnx_segmenter(config: PerceptionConfig, camera=None, mount=None) -> OnnxSegmenter:
    """Registry factory of ``onnx``: the model ``config.checkpoint`` with the configured traversable classes."""
    from egonav.perception import traversable_class_ids

    return OnnxSegmenter(config.checkpoint, traversable_class_ids(config))
