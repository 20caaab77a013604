"""Goals as images: the node a photograph shows, the exclusion radius, the ratio test, ambiguity."""

import math

import numpy as np
import pytest

from egonav.localization.goal import AmbiguousGoalError, find_goal_node
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.vpr.base import DescriptorMismatchError


class ColourDescriptor:
    """A 3-d descriptor: the image's mean colour, unit length (hand-checkable similarities)."""

    name, dim = "mean-colour", 3

    def describe(self, images):
        means = np.array([img.reshape(-1, 3).mean(axis=0) for img in images], dtype=np.float32)
        return means / np.linalg.norm(means, axis=1, keepdims=True)


def image(rgb):
    return np.full((16, 16, 3), rgb, dtype=np.uint8)


def line_map(colours, spacing_m=0.5):
    """Nodes every ``spacing_m`` along x, one view each of a flat colour, described by ColourDescriptor."""
    n = len(colours)
    poses = np.column_stack([np.arange(n) * spacing_m, np.zeros(n), np.zeros(n)])
    views = tuple(MapView(image(c), None, 0, i, float(i)) for i, c in enumerate(colours))
    edges = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    topomap = TopoMap(poses, views, np.arange(n), edges)
    return topomap.with_descriptors(DescriptorSet("mean-colour", ColourDescriptor().describe([v.rgb for v in views])))


def test_an_image_of_the_map_is_its_node_with_full_confidence():
    topomap = line_map([(200, 10, 10), (10, 200, 10), (10, 10, 200), (100, 100, 10)])
    match = find_goal_node(topomap, image((10, 200, 10)), ColourDescriptor())
    assert (match.node, match.view) == (1, 1)
    assert match.similarity == pytest.approx(1.0) and match.confidence == pytest.approx(1.0)
    assert match.candidates[0] == (1, pytest.approx(1.0))


def test_confidence_is_one_minus_the_ratio_of_matching_distances():
    # nodes 0 and 3 lie 1.5 m apart (beyond the 1 m exclusion): best 0.8, elsewhere 0.5 by construction
    red, green = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    query = 0.8 * red + 0.6 * green  # unit: similarity 0.8 to red, 0.6 to green
    topomap = line_map([(255, 0, 0), (0, 0, 255), (0, 0, 255), (0, 255, 0)])

    class Fixed(ColourDescriptor):
        def describe(self, images):
            return np.array([query], dtype=np.float32)

    match = find_goal_node(topomap, image((0, 0, 0)), Fixed())
    assert match.node == 0
    expected_ratio = math.sqrt(2 - 2 * 0.8) / math.sqrt(2 - 2 * 0.6)
    assert match.confidence == pytest.approx(1 - expected_ratio, abs=1e-6)


def test_neighbours_within_the_exclusion_radius_are_not_competitors():
    # node 1 (0.5 m from node 0) looks almost the same: the same place a step away, not an ambiguity
    topomap = line_map([(200, 10, 10), (198, 12, 10), (10, 10, 200), (10, 200, 10)])
    match = find_goal_node(topomap, image((200, 10, 10)), ColourDescriptor())
    assert match.node == 0 and match.confidence > 0.5
    assert match.candidates[0][0] == 0 and 1 not in [n for n, _ in match.candidates]


def test_two_far_places_that_look_alike_are_refused_naming_both():
    topomap = line_map([(200, 10, 10), (10, 10, 200), (10, 10, 200), (10, 200, 10), (10, 10, 200), (201, 10, 10)])
    with pytest.raises(AmbiguousGoalError, match=r"node 0 .*node 5|node 5 .*node 0") as err:
        find_goal_node(topomap, image((190, 30, 20)), ColourDescriptor())  # off both by about as much
    assert {n for n, _ in err.value.candidates[:2]} == {0, 5}


def test_the_map_must_hold_descriptors_of_the_backend():
    topomap = line_map([(200, 10, 10), (10, 200, 10)])
    other = TopoMap(topomap.poses, topomap.views, topomap.view_node, topomap.edges)
    with pytest.raises(DescriptorMismatchError, match="map describe"):
        find_goal_node(other, image((1, 2, 3)), ColourDescriptor())


def test_a_map_within_one_exclusion_radius_is_one_place():
    topomap = line_map([(200, 10, 10), (10, 200, 10)], spacing_m=0.3)
    match = find_goal_node(topomap, image((10, 200, 10)), ColourDescriptor())
    assert match.node == 1 and match.confidence == 1.0 and len(match.candidates) == 1
