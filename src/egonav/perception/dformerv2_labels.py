"""The label sets DFormerv2 checkpoints were trained on (torch-free, shared by the model and the segmenter)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DATASETS", "TRAVERSABLE_CLASSES", "DatasetSpec"]


@dataclass(frozen=True)
class DatasetSpec:
    """A training label set: class count, decoder width per size, and the RGB channel order it expects."""

    num_classes: int
    decoder_channels: dict
    bgr: bool


DATASETS = {
    "NYUDepthv2": DatasetSpec(40, {"S": 512, "B": 512, "L": 1024}, bgr=True),
    "SUNRGBD": DatasetSpec(37, {"S": 1024, "B": 1024, "L": 1024}, bgr=False),
}
TRAVERSABLE_CLASSES = (1, 19)  # floor, floor mat (both label sets)
