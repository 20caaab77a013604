import numpy as np
import pytest
from scipy.ndimage import label

from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import FAMILIES, generate_scene
from egonav.sim.scene import Semantic

ROBOT_RADIUS = 0.18


@pytest.mark.parametrize("family", list(FAMILIES))
def test_same_family_and_seed_give_the_same_scene(family):
    a, b = generate_scene(family, 3), generate_scene(family, 3)
    assert a.boxes == b.boxes and a.materials == b.materials
    assert generate_scene(family, 4).boxes != a.boxes


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_free_space_is_one_connected_region_reaching_every_room(family, seed):
    scene = generate_scene(family, seed)
    free = FreeSpace.from_scene(scene, ROBOT_RADIUS)
    labels, count = label(free.free, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel())[1:]
    main = 1 + int(np.argmax(sizes))
    assert sizes.max() > 0.9 * free.free.sum(), "free space is split into large separate regions"
    for x0, y0, x1, y1 in scene.rooms:
        cells = np.argwhere(labels == main)
        xy = free.grid.centre_of(cells)
        assert ((xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)).any()


def _farthest(free, xy):
    field = free.geodesic_from(xy)
    finite = np.where(np.isfinite(field), field, -1.0)
    ij = np.unravel_index(np.argmax(finite), field.shape)
    return free.grid.centre_of(np.array(ij)), float(finite[ij])


@pytest.mark.parametrize("family", ["apartment", "corridor", "office"])
def test_large_families_have_routes_longer_than_20_m(family):
    free = FreeSpace.from_scene(generate_scene(family, 0), ROBOT_RADIUS)
    one_end, _ = _farthest(free, free.grid.centre_of(np.argwhere(free.free)[0]))
    _, diameter = _farthest(free, one_end)  # double sweep: a lower bound of the geodesic diameter
    assert diameter > 20.0


def test_scenes_have_the_semantic_classes_and_repeated_doors():
    scene = generate_scene("corridor", 0)
    classes = {b.semantic for b in scene.boxes}
    assert {Semantic.FLOOR, Semantic.WALL, Semantic.DOOR, Semantic.FURNITURE, Semantic.CEILING} <= classes
    doors = [b for b in scene.boxes if b.semantic == Semantic.DOOR]
    assert len(doors) >= 6 and len({b.material for b in doors}) == 1  # identical doors


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="unknown layout family 'castle'; allowed: playroom"):
        generate_scene("castle", 0)
    with pytest.raises(ValueError, match="non-negative integer"):
        generate_scene("office", -1)
