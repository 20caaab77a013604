"""The diagnostic oracles read the simulator's truth: nearest node of Γ, 1 m ahead on the geodesic."""

import numpy as np

from egonav.bench.oracles import LocalizationOracle, Truth, WaypointOracle
from egonav.bench.runner import process_agent
from egonav.config import preset
from egonav.geometry import GridSpec, Pose2D
from egonav.localization import LocalizationConfig
from egonav.prediction.base import SubgoalQuery
from egonav.sim.freespace import FreeSpace
from egonav.sim.robot import RobotConfig
from egonav.vpr.matching import NodeDescriptors


def _l_corridor() -> FreeSpace:
    """Free space: a corridor along x (y in [0, 1]) from x = 0 to 4, then up along y at x in [3, 4]."""
    grid = GridSpec.covering(-1.0, 5.0, -1.0, 5.0, 0.05)
    centres = grid.centre_of(np.stack(np.meshgrid(np.arange(grid.rows), np.arange(grid.cols), indexing="ij"), -1))
    x, y = centres[..., 0], centres[..., 1]
    free = ((x > 0) & (x < 4) & (y > 0) & (y < 1)) | ((x > 3) & (x < 4) & (y > 0) & (y < 4))
    return FreeSpace(grid, ~free, np.where(free, 1.0, 0.0), free, 0.18)


def test_the_waypoint_oracle_follows_the_corridor_round_the_corner():
    truth = Truth(pose=np.array([2.5, 0.5, 0.0]), free=_l_corridor())
    oracle = WaypointOracle(truth)
    subgoal = Pose2D(3.5, 3.5, np.pi / 2)  # round the corner: straight at it would cut through the wall
    query = SubgoalQuery(np.zeros((4, 4, 3), np.uint8), Pose2D(2.5, 0.5, 0.0), subgoal)
    w = oracle.predict(query).waypoint
    world = Pose2D.from_array(truth.pose).apply(w[None, :2])[0]
    # the geodesic runs to the inner corner (3, 1), 0.71 m away, then up: 1 m along it lies past x = 3,
    # where the straight line toward the subgoal would be inside the wall (x 2.82, y 1.45)
    assert truth.free.is_free(world) and world[0] > 3.0 and world[1] < 1.4
    assert 0.9 < np.hypot(w[0], w[1]) < 1.15  # 1 m along the path, to a 5 cm cell (centre and diagonal step)
    truth.pose = np.array([3.5, 3.2, np.pi / 2])  # 0.3 m short of the subgoal: the subgoal itself
    np.testing.assert_allclose(oracle.predict(query).waypoint[:2], [0.3, 0.0], atol=1e-9)


def test_the_localization_oracle_matches_the_nearest_node_and_reports_the_true_heading(loop_map):
    truth = Truth(topomap=loop_map)
    nodes = NodeDescriptors(loop_map.with_descriptors(_unit_descriptors(loop_map)), "test", 4)
    path = loop_map.shortest_path(0, loop_map.num_nodes // 2)
    oracle = LocalizationOracle(path, nodes, LocalizationConfig(), truth=truth)
    target = int(path[3])
    truth.pose = np.r_[loop_map.poses[target, :2] + [0.02, -0.03], 1.0]
    step = oracle.step(np.ones(4) / 2.0)
    assert step.matched_node == target and step.m == 3 and not step.jump and step.pose.yaw == 1.0
    assert (step.pose.x, step.pose.y) == tuple(loop_map.poses[target, :2])
    assert step.subgoal_index == min(3 + LocalizationConfig().lookahead_nodes, len(path) - 1)


def _unit_descriptors(topomap):
    from egonav.topomap import DescriptorSet

    return DescriptorSet("test", np.full((len(topomap.views), 4), 0.5, np.float32))


def test_with_the_localization_oracle_recovery_never_starts():
    with_oracle, _ = process_agent(preset("egonav"), RobotConfig(), oracle="localization")
    without, _ = process_agent(preset("egonav"), RobotConfig())
    assert not with_oracle.config.localization.recovery
    assert without.config.localization.recovery
