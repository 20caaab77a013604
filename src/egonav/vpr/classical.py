"""Weight-free descriptors: patch-normalised thumbnails and HOG.

``hog`` (the default): histograms of oriented gradients (9 orientations, 10×10-pixel cells, 2×2-cell
blocks) of the grey image reduced to 80×60; 1260-d. ``thumbnail``: the grey image reduced by area averaging to 40×30, each value normalised by
the mean and spread of its 5×5 neighbourhood (local contrast normalisation, robust to lighting changes),
flattened and scaled to unit length; 1200-d. HOG is the default because it keeps window tracking
within one node under the simulator's lighting change where thumbnails do not (benchmarks/vpr_eval.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image
from scipy.ndimage import uniform_filter

from egonav.vpr.base import check_images, normalise_rows

if TYPE_CHECKING:
    from egonav.vpr import VprConfig

__all__ = ["HogBackend", "ThumbnailBackend", "hog_backend", "thumbnail_backend"]

_GREY = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _grey_resized(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    grey = (img.astype(np.float32) @ _GREY).astype(np.float32)
    return np.asarray(Image.fromarray(grey, mode="F").resize(size, Image.BOX), dtype=np.float32)


@dataclass(frozen=True)
class ThumbnailBackend:
    """Patch-normalised thumbnail descriptor (weight-free default)."""

    width: int = 40
    height: int = 30
    patch: int = 5

    @property
    def name(self) -> str:
        return f"thumbnail-{self.width}x{self.height}-p{self.patch}"

    @property
    def dim(self) -> int:
        return self.width * self.height

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        rows = []
        for img in check_images(images):
            small = _grey_resized(img, (self.width, self.height))
            mean = uniform_filter(small, self.patch, mode="reflect")
            spread = np.sqrt(np.maximum(uniform_filter(small * small, self.patch, mode="reflect") - mean * mean, 0.0))
            rows.append(((small - mean) / (spread + 4.0)).ravel())
        return normalise_rows(np.stack(rows))


@dataclass(frozen=True)
class HogBackend:
    """HOG descriptor of the reduced grey image."""

    width: int = 80
    height: int = 60
    cell: int = 10

    @property
    def name(self) -> str:
        return f"hog-{self.width}x{self.height}-c{self.cell}"

    @property
    def dim(self) -> int:
        blocks_x, blocks_y = self.width // self.cell - 1, self.height // self.cell - 1
        return blocks_x * blocks_y * 4 * 9

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        from skimage.feature import hog

        rows = [hog(_grey_resized(img, (self.width, self.height)), orientations=9,
                    pixels_per_cell=(self.cell, self.cell), cells_per_block=(2, 2), block_norm="L2-Hys",
                    feature_vector=True) for img in check_images(images)]
        return normalise_rows(np.stack(rows))


def thumbnail_backend(config: VprConfig) -> ThumbnailBackend:
    """Registry factory of ``thumbnail`` (no settings of its own)."""
    return ThumbnailBackend()


def hog_backend(config: VprConfig) -> HogBackend:
    """Registry factory of ``hog`` (no settings of its own)."""
    return HogBackend()
