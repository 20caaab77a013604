import math

import numpy as np
import pytest

from egonav.sim.freespace import FreeSpace, disk_hits_boxes
from egonav.sim.layouts import generate_scene

BOX = (np.array([[0.0, 0.0]]), np.array([[1.0, 0.5]]), np.array([0.0]))


def test_disk_vs_box_hand_cases():
    pts = np.array([[1.1, 0.0], [1.25, 0.0], [0.0, 0.69], [0.0, 0.71], [1.1, 0.6], [1.2, 0.7]])
    # corner (1, 0.5): (1.1, 0.6) is 0.141 m away (hit); (1.2, 0.7) is 0.283 m away (free)
    np.testing.assert_array_equal(disk_hits_boxes(pts, 0.2, *BOX), [True, False, True, False, True, False])


def test_rotated_box():
    centres, halves = np.array([[0.0, 0.0]]), np.array([[1.0, 0.1]])
    yaw = np.array([math.pi / 4])
    on_diagonal = np.array([[0.6, 0.6]])  # 0.85 m along the box's long axis
    off_diagonal = np.array([[0.6, -0.6]])  # 0.85 m across it
    assert disk_hits_boxes(on_diagonal, 0.05, centres, halves, yaw)[0]
    assert not disk_hits_boxes(off_diagonal, 0.5, centres, halves, yaw)[0]


def test_grid_agrees_with_exact_test():
    scene = generate_scene("apartment", 0)
    free = FreeSpace.from_scene(scene, 0.18)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = scene.bounds
    pts = rng.uniform([x0 + 0.2, y0 + 0.2], [x1 - 0.2, y1 - 0.2], (3000, 2))
    exact = ~disk_hits_boxes(pts, 0.18, *scene.footprints(0.02, 1.0))
    agreement = (free.is_free(pts) == exact).mean()
    assert agreement > 0.97, agreement


def test_geodesic_distance_in_an_empty_room_is_euclidean():
    scene = generate_scene("playroom", 0)
    free = FreeSpace.from_scene(scene, 0.18)
    a = free.grid.centre_of(np.argwhere(free.free)[0])
    field = free.geodesic_from(a)
    # geodesic is never shorter than the straight line, and 8-connected paths are at most 8 % longer
    cells = np.argwhere(np.isfinite(field))
    straight = np.linalg.norm(free.grid.centre_of(cells) - a, axis=1)
    ratio = field[cells[:, 0], cells[:, 1]][straight > 1] / straight[straight > 1]
    assert ratio.min() >= 0.999 and np.median(ratio) < 1.08


def test_positions_inside_obstacles_are_rejected():
    scene = generate_scene("playroom", 0)
    free = FreeSpace.from_scene(scene, 0.18)
    with pytest.raises(ValueError, match="not in free space"):
        free.geodesic_from(np.array([-5.0, -5.0]))
