import numpy as np
import pytest

from egonav.sim.collect import collect_map
from egonav.sim.episodes import LEVELS, sample_episode, scene_order
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.robot import RobotConfig
from egonav.topomap import load_topomap, save_topomap

ROBOT = RobotConfig(width_px=64, height_px=48)


@pytest.fixture(scope="module")
def apartment():
    scene = generate_scene("apartment", 0)
    return scene, FreeSpace.from_scene(scene, ROBOT.radius_m, ROBOT.height_m), collect_map(scene, ROBOT)


def test_collected_map_is_a_graph_with_revisits(apartment, tmp_path):
    scene, free, topomap = apartment
    assert len(set(topomap.components().tolist())) == 1
    views = np.bincount(topomap.view_node)
    assert (views > 1).sum() >= 10  # the tour comes back through rooms it visited
    chain = topomap.edges[topomap.edges[:, 1] == topomap.edges[:, 0] + 1]  # consecutive new nodes of the drive
    step = np.linalg.norm(topomap.poses[chain[:, 1], :2] - topomap.poses[chain[:, 0], :2], axis=1)
    assert np.median(step) == pytest.approx(0.25, abs=0.02)
    ends = topomap.poses[topomap.edges][:, :, :2]
    assert np.linalg.norm(ends[:, 0] - ends[:, 1], axis=1).max() < 0.25 + 2 * 0.2 + 0.05  # merges bridge ≤ 2 radii
    assert free.is_free(topomap.poses[:, :2]).all()
    assert all(v.depth is not None and v.rgb.shape == (48, 64, 3) for v in topomap.views)
    loaded = load_topomap(save_topomap(topomap, tmp_path / "m"))
    assert loaded.num_nodes == topomap.num_nodes


@pytest.mark.parametrize("level", list(LEVELS))
def test_episodes_respect_their_level_and_are_reproducible(apartment, level):
    scene, free, topomap = apartment
    lo, hi = LEVELS[level]
    drawn = [sample_episode(level, seed, "apartment", 0, topomap, free) for seed in range(3)]
    assert drawn == [sample_episode(level, seed, "apartment", 0, topomap, free) for seed in range(3)]
    episodes = [e for e in drawn if e is not None]
    assert len(episodes) >= 1
    assert all(lo <= e.geodesic_m < hi for e in episodes)
    assert all(e.map_path_m >= e.geodesic_m * 0.9 for e in episodes)
    assert all(free.is_free(np.array(e.start_pose[:2])) for e in episodes)


def test_dynamic_people_cross_the_route(apartment):
    scene, free, topomap = apartment
    episode = sample_episode("medium", 0, "apartment", 0, topomap, free, dynamic_people=2)
    assert len(episode.people) == 2
    for person in episode.people:
        assert np.linalg.norm(np.subtract(person.a, person.b)) > 0.5
        assert free.is_free(np.array(person.start)) and 0.5 <= person.speed_mps <= 1.4
    again = sample_episode("medium", 0, "apartment", 0, topomap, free, dynamic_people=2)
    assert again.people == episode.people  # seeded: the same crowd for the same episode
    assert len(sample_episode("medium", 0, "apartment", 0, topomap, free, dynamic_people=8).people) == 8
    static = sample_episode("medium", 0, "apartment", 0, topomap, free)
    assert (static.start_node, static.goal_node, static.start_pose) == (episode.start_node, episode.goal_node,
                                                                         episode.start_pose)


def test_scene_order_depends_on_level_and_seed():
    assert scene_order("short", 0) == scene_order("short", 0)
    assert scene_order("short", 0) != scene_order("short", 1) or scene_order("short", 0) != scene_order("long", 0)
    with pytest.raises(ValueError, match="unknown level 'huge'"):
        scene_order("huge", 0)
