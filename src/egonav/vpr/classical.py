"""Weight-free descriptors: patch-normalised thumbnails and HOG.

``hog`` (the default): histograms of oriented gradients (9 orientations, 10×10-pixel cells, 2×2-cell
blocks) of the grey image reduced to 80×60, each block's 36 values followed by its mean chromaticity (r, g)
less the image's mean, weighted by ``colour_weight`` (10); 1330-d, a grid of 5 × 7 blocks. Two HOG descriptors are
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
    colour_weight: float = 10.0

    @property
    def name(self) -> str:
        colour = f"-rg{self.colour_weight:g}" if self.colour_weight else ""
        return f"hog-{self.width}x{self.height}-c{self.cell}{colour}"

    @property
    def grid(self) -> tuple[int, int]:
        """(rows, columns) of the descriptor's blocks."""
        return self.height // self.cell - 1, self.width // self.cell - 1

    @property
    def dim(self) -> int:
        rows, columns = self.grid
        return rows * columns * (4 * 9 + (2 if self.colour_weight else 0))

    def similarity(self, queries: np.ndarray, refs: np.ndarray) -> np.ndarray:
        """(L, V) similarity of (L, dim) queries to (V, dim) views: the best cosine over horizontal offsets of up
        to ``max_shift`` block columns (:func:`shifted_grid_similarity`)."""
        return shifted_grid_similarity(queries, refs, self.grid, self.max_shift)

    def describe(self, images: Sequence[np.ndarray]) -> np.ndarray:
        from skimage.feature import hog

        rows = []
        for img in check_images(images):
            blocks = hog(_grey_resized(img, (self.width, self.height)), orientations=9,
                         pixels_per_cell=(self.cell, self.cell), cells_per_block=(2, 2), block_norm="L2-Hys",
                         feature_vector=False)
            blocks = blocks.reshape(*self.grid, -1)
            if self.colour_weight:
                blocks = np.concatenate([blocks, self.colour_weight * self._block_chroma(img)], axis=2)
            rows.append(blocks.ravel())
        return normalise_rows(np.stack(rows))

    def _block_chroma(self, img: np.ndarray) -> np.ndarray:
        """(rows, columns, 2) mean chromaticity r, g (r + g + b = 1) of each block's pixels in the reduced image,
        less the whole image's mean (grey world: a colour cast of the light shifts every block alike)."""
        small = np.asarray(Image.fromarray(img).resize((self.width, self.height), Image.BOX), dtype=np.float32)
        chroma = (small[..., :2] + 1.0) / (small.sum(axis=2, keepdims=True) + 3.0)  # grey (black too): 1/3 each
        chroma -= chroma.reshape(-1, 2).mean(axis=0)
        cells_y, cells_x = self.height // self.cell, self.width // self.cell
        cells = chroma[:cells_y * self.cell, :cells_x * self.cell].reshape(
            cells_y, self.cell, cells_x, self.cell, 2).mean(axis=(1, 3))
        return (cells[:-1, :-1] + cells[1:, :-1] + cells[:-1, 1:] + cells[1:, 1:]) / 4.0


def thumbnail_backend(config: VprConfig) -> ThumbnailBackend:
    """Registry factory of ``thumbnail`` (no settings of its own)."""
    return ThumbnailBackend()


def hog_backend(config: VprConfig) -> HogBackend:
    """Registry factory of ``hog`` (``vpr.hog_max_shift``, ``vpr.hog_colour_weight``)."""
    return HogBackend(max_shift=config.hog_max_shift, colour_weight=config.hog_colour_weight)
