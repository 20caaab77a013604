"""The weight-free descriptors (HOG, thumbnail): shapes, names, invariances, and what they tell apart."""

import numpy as np
import pytest

from egonav.check import check_descriptor, synthetic_frame
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.classical import HogBackend, ThumbnailBackend


@pytest.mark.parametrize("backend", [HogBackend(), ThumbnailBackend()], ids=["hog", "thumbnail"])
def test_builtin_descriptors_honour_the_protocol(backend):
    check_descriptor(backend)


def test_dims_follow_from_the_settings():
    # HOG 80×60 in 10 px cells: 7×5 blocks of 2×2 cells × 9 orientations
    assert HogBackend().dim == 7 * 5 * 4 * 9 == 1260
    assert ThumbnailBackend().dim == 40 * 30
    assert HogBackend(width=40, height=30, cell=10).dim == 3 * 2 * 36


def test_names_carry_the_settings_so_descriptors_are_never_mixed():
    assert HogBackend().name == "hog-80x60-c10" and ThumbnailBackend().name == "thumbnail-40x30-p5"
    assert HogBackend(cell=5).name != HogBackend().name


def test_the_registry_builds_the_default_backend():
    assert make_descriptor(VprConfig()).name == HogBackend().name


def test_thumbnail_is_invariant_to_a_global_brightness_offset():
    rgb = synthetic_frame(seed=3).rgb
    brighter = np.clip(rgb.astype(int) + 20, 0, 255).astype(np.uint8)
    a, b = ThumbnailBackend().describe([rgb, brighter])
    assert float(a @ b) > 0.99  # patch normalisation removes the offset (up to clipping)


def test_hog_is_invariant_to_a_contrast_scale():
    rgb = synthetic_frame(seed=4).rgb
    scaled = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    a, b = HogBackend().describe([rgb, scaled])
    assert float(a @ b) > 0.95  # gradients scale uniformly; block normalisation cancels it


def _room(door_left_px: int) -> np.ndarray:
    """A 240×360 view: textured wall, a dark door 60 px wide from ``door_left_px``, a floor below row 160."""
    rng = np.random.default_rng(1)
    img = np.full((240, 360, 3), 200, np.uint8) + rng.integers(0, 8, (240, 360, 3), dtype=np.uint8)
    img[160:] = (120, 90, 60)
    img[20:160, door_left_px:door_left_px + 60] = (60, 40, 30)
    return img


@pytest.mark.parametrize("backend", [HogBackend(), ThumbnailBackend()], ids=["hog", "thumbnail"])
def test_a_slightly_shifted_view_is_nearer_than_another_place(backend):
    place, elsewhere = _room(80), _room(240)
    view, shifted, other = backend.describe([place[:, :320], place[:, 6:326], elsewhere[:, :320]])
    assert float(view @ shifted) > float(view @ other)


def test_images_of_different_sizes_in_one_batch_are_refused():
    with pytest.raises(ValueError, match="differs from image 0"):
        HogBackend().describe([np.zeros((60, 80, 3), np.uint8), np.zeros((61, 80, 3), np.uint8)])


def test_tiny_images_are_refused():
    with pytest.raises(ValueError, match="too small"):
        ThumbnailBackend().describe([np.zeros((8, 8, 3), np.uint8)])
