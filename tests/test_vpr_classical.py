"""The weight-free descriptors (HOG, thumbnail): shapes, names, invariances, and what they tell apart."""

import numpy as np
import pytest

from egonav.check import check_descriptor, synthetic_frame
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.classical import HogBackend, ThumbnailBackend, shifted_grid_similarity
from egonav.vpr.matching import NodeDescriptors


def _chain_map(descriptors: DescriptorSet) -> TopoMap:
    n = len(descriptors.vectors)
    rgb = np.zeros((16, 16, 3), np.uint8)
    return TopoMap(np.column_stack([np.arange(n) * 0.25, np.zeros(n), np.zeros(n)]),
                   tuple(MapView(rgb, None, 0, i, 0.0) for i in range(n)), np.arange(n),
                   np.column_stack([np.arange(n - 1), np.arange(1, n)]), descriptors)


@pytest.mark.parametrize("backend", [HogBackend(), ThumbnailBackend()], ids=["hog", "thumbnail"])
def test_builtin_descriptors_honour_the_protocol(backend):
    check_descriptor(backend)


def test_dims_follow_from_the_settings():
    # HOG 80×60 in 10 px cells: 7×5 blocks of 2×2 cells × 9 orientations, and each block's chromaticity (r, g)
    assert HogBackend().dim == 7 * 5 * (4 * 9 + 2) == 1330
    assert HogBackend(colour_weight=0.0).dim == 7 * 5 * 4 * 9 == 1260
    assert ThumbnailBackend().dim == 40 * 30
    assert HogBackend(width=40, height=30, cell=10, colour_weight=0.0).dim == 3 * 2 * 36


def test_names_carry_the_settings_so_descriptors_are_never_mixed():
    assert HogBackend().name == "hog-80x60-c10-rg10" and ThumbnailBackend().name == "thumbnail-40x30-p5"
    assert HogBackend(colour_weight=0.0).name == "hog-80x60-c10"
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


def test_shifted_grid_similarity_at_offset_zero_is_the_cosine():
    rng = np.random.default_rng(0)
    q, r = rng.standard_normal((3, 60)), rng.standard_normal((4, 60))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    np.testing.assert_allclose(shifted_grid_similarity(q, r, (2, 5), 0), q @ r.T, atol=1e-6)


def test_shifted_grid_similarity_lines_up_a_grid_moved_by_one_column():
    # one row of three one-value cells: query (1, 2, 0) against reference (2, 0, 5); at offset +1 query
    # columns 1..2 = (2, 0) meet reference columns 0..1 = (2, 0): cosine 1
    q, r = np.array([[1.0, 2.0, 0.0]]), np.array([[2.0, 0.0, 5.0]])
    assert shifted_grid_similarity(q, r, (1, 3), 0)[0, 0] == pytest.approx(2.0 / (np.sqrt(5) * np.sqrt(29)))
    assert shifted_grid_similarity(q, r, (1, 3), 1)[0, 0] == pytest.approx(1.0)


def test_shifted_grid_similarity_refuses_descriptors_that_are_not_the_grid():
    with pytest.raises(ValueError, match="grids of 2×5"):
        shifted_grid_similarity(np.ones((1, 61)), np.ones((1, 61)), (2, 5), 1)


def test_hog_matches_a_view_turned_by_two_block_columns():
    blocks = np.random.default_rng(5).integers(0, 256, (12, 16, 3), dtype=np.uint8)
    rgb = np.kron(blocks, np.ones((20, 20, 1), np.uint8))  # 320×240 of random 20 px squares
    turned = np.roll(rgb, 2 * rgb.shape[1] // 8, axis=1)  # two of the eight 10 px cells of the 80 px image
    plain, shifted = HogBackend(max_shift=0), HogBackend(max_shift=2)
    a, b = plain.describe([rgb, turned])
    assert shifted.similarity(a[None], b[None])[0, 0] > 0.99
    assert plain.similarity(a[None], b[None])[0, 0] < 0.95


def test_the_config_sets_hogs_offsets_and_the_node_matcher_uses_them():
    backend = make_descriptor(VprConfig(hog_max_shift=1))
    assert backend.max_shift == 1
    rng = np.random.default_rng(1)
    vectors = rng.random((3, backend.dim)).astype(np.float32)
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    topomap = _chain_map(DescriptorSet(backend.name, vectors))
    nodes = NodeDescriptors.for_backend(topomap, backend)
    np.testing.assert_allclose(nodes.similarity(vectors[0]), backend.similarity(vectors[:1], vectors)[0], atol=1e-6)


def test_a_grey_image_adds_no_colour_to_hog():
    grey = np.repeat(synthetic_frame(seed=6).rgb.mean(axis=2, keepdims=True).astype(np.uint8), 3, axis=2)
    with_colour = HogBackend().describe([grey])[0].reshape(5, 7, 38)
    plain = HogBackend(colour_weight=0.0).describe([grey])[0].reshape(5, 7, 36)
    np.testing.assert_allclose(with_colour[..., 36:], 0.0, atol=1e-4)
    np.testing.assert_allclose(with_colour[..., :36], plain, atol=1e-4)


def test_hogs_block_colour_is_the_chromaticity_less_the_images_mean():
    rgb = np.zeros((240, 320, 3), np.uint8)
    rgb[:, :160] = (200, 100, 100)  # left half reddish: r = 0.5, g = 0.25
    rgb[:, 160:] = (100, 100, 200)  # right half bluish: r = g = 0.25
    chroma = HogBackend()._block_chroma(rgb)
    # image mean (0.375, 0.25); block column 0 lies in the left half, column 6 in the right, column 3 straddles
    np.testing.assert_allclose(chroma[:, 0], [[0.125, 0.0]] * 5, atol=2e-3)
    np.testing.assert_allclose(chroma[:, 6], [[-0.125, 0.0]] * 5, atol=2e-3)
    np.testing.assert_allclose(chroma[:, 3], [[0.0, 0.0]] * 5, atol=2e-3)


def test_hogs_colour_tells_apart_two_rooms_of_one_layout():
    blocks = np.random.default_rng(7).integers(60, 200, (12, 16), dtype=np.uint8)
    grey = np.kron(blocks, np.ones((20, 20), np.uint8))
    warm = np.stack([grey, (grey * 0.8).astype(np.uint8), (grey * 0.6).astype(np.uint8)], axis=2)
    warm[120:] = np.stack([grey[120:] * 0.6, grey[120:] * 0.8, grey[120:]], axis=2).astype(np.uint8)  # blue floor
    cool = warm.copy()
    cool[120:] = warm[120:, :, ::-1]  # the same room with a warm floor
    plain, coloured = HogBackend(colour_weight=0.0), HogBackend()
    a, b = plain.describe([warm, cool])
    c, d = coloured.describe([warm, cool])
    assert float(a @ b) > 0.97  # grey HOG sees one room twice
    assert float(c @ d) < float(a @ b) - 0.1
