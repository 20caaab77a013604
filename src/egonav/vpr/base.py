"""The descriptor backend protocol and the checks every backend shares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["DescriptorBackend", "DescriptorMismatchError", "check_images", "normalise_rows"]

MIN_IMAGE_SIDE_PX = 16


class DescriptorMismatchError(ValueError):
    """Descriptors of different backends or sizes were about to be compared."""


@runtime_checkable
class DescriptorBackend(Protocol):
    """Maps RGB images to unit-L2 float32 descriptors.

    ``name`` identifies the backend and its settings (two backends with the same name produce
    comparable descriptors); ``dim`` is the descriptor length.
    """

    name: str
    dim: int

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        """(N, dim) float32 unit-L2 descriptors of N H×W×3 uint8 images."""
        ...


def check_images(images: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Validate a batch of RGB images (H×W×3 uint8, each side ≥ 16 px, all one size)."""
    out = list(images)
    if not out:
        raise ValueError("no images given")
    shape = None
    for i, img in enumerate(out):
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"image {i}: expected an H×W×3 uint8 array, got "
                             f"{getattr(img, 'shape', type(img))} {getattr(img, 'dtype', '')}")
        if min(img.shape[:2]) < MIN_IMAGE_SIDE_PX:
            raise ValueError(f"image {i}: {img.shape[1]}×{img.shape[0]} is too small (each side ≥ {MIN_IMAGE_SIDE_PX} px)")
        if shape is not None and img.shape != shape:
            raise ValueError(f"image {i}: size {img.shape} differs from image 0's {shape}")
        shape = img.shape
    return out


def normalise_rows(x: np.ndarray) -> np.ndarray:
    """Rows scaled to unit L2 norm (zero rows stay zero), float32."""
    x = np.asarray(x, dtype=np.float32)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    return x / np.maximum(norm, 1e-12)
