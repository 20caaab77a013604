"""The temporal-distance tracker (the official GNM/ViNT/NoMaD loop): radius, closest node, subgoal, goal."""

import numpy as np
import pytest

from egonav.localization import TRACKERS, LocalizationConfig


class Distances:
    """A predictor's distance head by hand: distance = |node position along Γ − ``at``|·``scale``, recording
    which views it was asked about."""

    def __init__(self, at: float, scale: float = 1.0) -> None:
        self.at, self.scale, self.asked = at, scale, []

    def __call__(self, views):
        self.asked.append(list(views))
        return np.abs(np.asarray(views, dtype=float) - self.at) * self.scale


def tracker(length=20, start=0, **config):
    """A tracker along a path of ``length`` nodes whose views are numbered as the nodes' positions."""
    from types import SimpleNamespace

    path = np.arange(length)
    nodes = SimpleNamespace(views_of=lambda ids: [np.array([i]) for i in ids])
    return TRACKERS.make("temporal-distance", path, nodes, LocalizationConfig(**config), start,
                         path_views=[np.array([i]) for i in path])


def test_the_window_is_the_radius_around_the_last_closest_node():
    t = tracker(start=6)
    t.distances = Distances(at=8.0)
    step = t.step(np.zeros(4))
    assert t.distances.asked == [[2, 3, 4, 5, 6, 7, 8, 9, 10, 11]]  # 6 − 4 … 6 + 4 + 1, inclusive
    assert (step.m, step.matched_node) == (8, 8)


def test_the_subgoal_is_the_next_node_when_the_closest_is_close():
    t = tracker(start=6)
    t.distances = Distances(at=8.0)  # node 8 at distance 0 < 3: the subgoal moves on to node 9
    assert t.step(np.zeros(4)).subgoal_index == 9
    far = tracker(start=6)
    far.distances = Distances(at=8.2, scale=20.0)  # node 8 at distance 4 ≥ 3: it is the subgoal itself
    assert far.step(np.zeros(4)).subgoal_index == 8


def test_the_goal_is_reached_when_it_is_the_closest_node():
    t = tracker(length=6, start=3)
    t.distances = Distances(at=5.0)
    step = t.step(np.zeros(4))
    assert step.reached_goal and step.subgoal_index == 5 and not step.jump


def test_without_the_predictors_distances_it_refuses_to_run():
    with pytest.raises(RuntimeError, match="distances"):
        tracker().step(np.zeros(4))


def test_an_agent_with_a_predictor_without_a_distance_head_is_refused():
    import dataclasses

    from egonav.agent import EgoNavAgent
    from egonav.config import preset
    from egonav.sim.robot import RobotConfig

    config = preset("egonav")
    config = dataclasses.replace(config, localization=dataclasses.replace(config.localization,
                                                                          tracker="temporal-distance"))
    robot = RobotConfig(width_px=160, height_px=120)
    with pytest.raises(ValueError, match="needs a predictor with a distance head.*map-poses has none"):
        EgoNavAgent(config, robot.camera(), robot.mount())  # the default predictor: map-poses
