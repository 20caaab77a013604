import numpy as np
import pytest

from egonav.topomap import Frame, MapBuildConfig, NodeNotInMapError, UnreachableGoalError, build_topomap
from egonav.topomap.synthetic import polyline_poses


def _frames(poses):
    rgb = np.zeros((4, 4, 3), np.uint8)
    return [Frame(rgb, None, tuple(p), 0.1 * i) for i, p in enumerate(poses)]


def _node_at(topomap, x, y):
    d = np.linalg.norm(topomap.poses[:, :2] - [x, y], axis=1)
    assert d.min() < 1e-6, f"no node at ({x}, {y})"
    return int(np.argmin(d))


def test_nodes_every_quarter_metre_along_a_straight_drive():
    topomap = build_topomap([_frames(polyline_poses([(0, 0), (2, 0)], 0.05))])
    np.testing.assert_allclose(topomap.poses[:, 0], np.arange(0, 2.01, 0.25), atol=1e-9)
    assert topomap.num_edges == topomap.num_nodes - 1


def test_loop_with_revisit_is_one_component_with_merged_views(loop_map):
    assert len(set(loop_map.components().tolist())) == 1
    views = np.bincount(loop_map.view_node)
    # the loop's closing frame and both ends of the crossing coincide with existing nodes
    assert views[_node_at(loop_map, 0, 0)] == 2
    assert views[_node_at(loop_map, 2, 0)] == 2
    assert views[_node_at(loop_map, 2, 2)] == 2
    sequences = {loop_map.views[v].sequence for v in loop_map.views_of(_node_at(loop_map, 2, 0))}
    assert sequences == {0, 1}


def test_shortest_path_takes_the_crossing(loop_map):
    start, goal = _node_at(loop_map, 2, 0), _node_at(loop_map, 2, 2)
    path = loop_map.shortest_path(start, goal)
    assert path[0] == start and path[-1] == goal
    np.testing.assert_allclose(loop_map.poses[path, 0], 2.0, atol=1e-9)  # straight across, not round the loop
    assert loop_map.path_length_m(path) == pytest.approx(2.0)
    assert len(path) == 9
    metric = loop_map.shortest_path(start, goal, weight="metric")
    np.testing.assert_array_equal(metric, path)


def test_shortest_path_errors_name_the_problem(loop_map):
    with pytest.raises(NodeNotInMapError, match=r"node 9999 is not in the map"):
        loop_map.shortest_path(0, 9999)
    apart = build_topomap([_frames(polyline_poses([(0, 0), (1, 0)], 0.05)),
                           _frames(polyline_poses([(5, 5), (6, 5)], 0.05))])
    with pytest.raises(UnreachableGoalError, match="cannot be reached"):
        apart.shortest_path(0, apart.num_nodes - 1)


def test_metric_and_hop_weights_can_differ():
    # A to B: 2 long hops over (2, 3) (7.2 m) or 4 short hops along the x axis (4 m).
    config = MapBuildConfig(node_spacing_m=0.99, merge_radius_m=0.1)
    over_the_top = _frames([(0, 0, 0), (2, 3, 0), (4, 0, 0)])
    along_the_axis = _frames([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0)])
    topomap = build_topomap([over_the_top, along_the_axis], config)
    a, b = _node_at(topomap, 0, 0), _node_at(topomap, 4, 0)
    hops = topomap.shortest_path(a, b, weight="hops")
    metric = topomap.shortest_path(a, b, weight="metric")
    assert len(hops) == 3 and topomap.path_length_m(hops) == pytest.approx(2 * np.hypot(2, 3))
    assert len(metric) == 5 and topomap.path_length_m(metric) == pytest.approx(4.0)


def test_merge_radius_must_be_below_spacing():
    with pytest.raises(ValueError, match="merge_radius_m"):
        build_topomap([_frames([(0, 0, 0)])], MapBuildConfig(node_spacing_m=0.25, merge_radius_m=0.25))


def test_empty_and_non_finite_input():
    with pytest.raises(ValueError, match="no frames"):
        build_topomap([])
    with pytest.raises(ValueError, match="not finite"):
        build_topomap([_frames([(0, 0, 0), (np.nan, 0, 0)])])
