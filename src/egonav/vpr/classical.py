"""Weight-free descriptors: patch-normalised thumbnails and HOG.

``hog`` (the default): histograms of oriented gradients (9 orientations, 10×10-pixel cells, 2×2-cell
blocks) of the grey image reduced to 80×60; 1260-d, a grid of 5 × 7 blocks. Two HOG descriptors are
compared over horizontal offsets of up to ``max_shift`` block columns (11.25° of the 90° view each), so a
place seen turned by up to about 20° still lines up (:func:`shifted_grid_similarity`). ``thumbnail``: the grey image reduced by area averaging to 40×30, each value normalised by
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

__all__ = ["HogBackend", "ThumbnailBackend", "hog_backend", "shifted_grid_similarity", "thumbnail_backend"]

_GREY = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _grey_resized(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    grey = (img.astype(np.float32) @ _GREY).astype(np.float32)
    return np.asarray(Image.fromarray(grey, mode="F").resize(size, Image.BOX), dtype=np.float32)


def shifted_grid_similarity(queries: np.ndarray, refs: np.ndarray, grid: tuple[int, int], max_shift: int) -> np.ndarray:
    """(L, V) best cosine similarity of (L, D) queries to (V, D) references over horizontal offsets.

    Each descriptor is a row-major grid of ``grid`` = (rows, columns) cells of D / (rows · columns) values.
    At offset s (−``max_shift`` … ``max_shift`` columns) query column i + s meets reference column i; only
    the columns the two share count, each side renormalised over them. At offset 0 this is the plain
    cosine of the whole vectors.
    """
    rows, columns = grid
    q, r = np.asarray(queries, dtype=np.float32), np.asarray(refs, dtype=np.float32)
    if q.shape[1] != r.shape[1] or q.shape[1] % (rows * columns):
        raise ValueError(f"descriptors of {q.shape[1]} and {r.shape[1]} values are not both grids of {rows}×{columns} cells")
    cells_q, cells_r = q.reshape(len(q), rows, columns, -1), r.reshape(len(r), rows, columns, -1)
    energy_q = np.einsum("lycf,lycf->lc", cells_q, cells_q)
    energy_r = np.einsum("vycf,vycf->vc", cells_r, cells_r)
    best = np.full((len(q), len(r)), -1.0, dtype=np.float32)
    reach = min(max_shift, columns - 1)
    for s in range(-reach, reach + 1):
        cols_q, cols_r = slice(max(s, 0), columns + min(s, 0)), slice(max(-s, 0), columns + min(-s, 0))
        dots = cells_q[:, :, cols_q].reshape(len(q), -1) @ cells_r[:, :, cols_r].reshape(len(r), -1).T
        norms = np.sqrt(energy_q[:, cols_q].sum(axis=1))[:, None] * np.sqrt(energy_r[:, cols_r].sum(axis=1))[None, :]
        np.maximum(best, dots / np.maximum(norms, 1e-12), out=best)
    return best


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
    max_shift: int = 2

    @property
    def name(self) -> str:
        return f"hog-{self.width}x{self.height}-c{self.cell}"

    @property
    def grid(self) -> tuple[int, int]:
        """(rows, columns) of the descriptor's blocks."""
        return self.height // self.cell - 1, self.width // self.cell - 1

    @property
    def dim(self) -> int:
        rows, columns = self.grid
        return rows * columns * 4 * 9

    def similarity(self, queries: np.ndarray, refs: np.ndarray) -> np.ndarray:
        """(L, V) similarity of (L, dim) queries to (V, dim) views: the best cosine over horizontal offsets of up
        to ``max_shift`` block columns (:func:`shifted_grid_similarity`)."""
        return shifted_grid_similarity(queries, refs, self.grid, self.max_shift)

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
    """Registry factory of ``hog`` (``vpr.hog_max_shift``)."""
    return HogBackend(max_shift=config.hog_max_shift)
