import dataclasses
import math

import numpy as np
import pytest

from egonav.observation import Command
from egonav.planner import ModulationConfig, PlannerConfig
from egonav.planner.falco import FalcoPlanner, PlannerParams, obstacle_cloud
from egonav.planner.follower import PathFollower
from egonav.planner.library import NUM_PATHS, library_paths
from egonav.planner.modulation import default_params, modulate, modulation_factors

CFG = PlannerConfig()
DEFAULT = default_params(CFG)


def _wall(x0, x1, y0, y1, step=0.05, heights=(0.1, 0.3, 0.5, 0.7)):
    """Points on a vertical wall segment, one column every ``step`` with a few heights (like voxels)."""
    n = max(2, int(round(max(abs(x1 - x0), abs(y1 - y0)) / step)) + 1)
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    return np.array([(x, y, z) for x, y in zip(xs, ys) for z in heights])


def _min_distance(path: np.ndarray, points: np.ndarray) -> float:
    seg_a, seg_b = path[:-1], path[1:]
    d = seg_b - seg_a
    t = np.clip(((points[:, None, :2] - seg_a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    closest = seg_a + t[..., None] * d
    return float(np.linalg.norm(points[:, None, :2] - closest, axis=-1).min())


def test_library_matches_the_reference_construction():
    paths, groups = library_paths()
    assert paths.shape == (NUM_PATHS, 301, 2) and np.bincount(groups).tolist() == [49] * 7
    end_bearing = np.degrees(np.arctan2(paths[:, -1, 1], paths[:, -1, 0]))
    assert end_bearing.max() == pytest.approx(55.96, abs=0.02)
    # the first metre is shared by the group and straight in θ: θ(1) = shift1
    np.testing.assert_allclose(np.degrees(np.arctan2(paths[::49, 100, 1], paths[::49, 100, 0])), np.arange(-27, 28, 9),
                               atol=1e-9)
    assert np.allclose(paths[0, :101], paths[48, :101])


def test_in_a_corridor_the_path_stays_between_the_walls():
    walls = np.r_[_wall(0, 4, 0.8, 0.8), _wall(0, 4, -0.8, -0.8)]
    plan = FalcoPlanner(CFG, 90.0).plan(walls, np.array([3.0, 0.2]), DEFAULT)
    assert plan.status == "path"
    assert np.abs(plan.path[:, 1]).max() < 0.8 - CFG.robot_radius_m
    assert plan.path[-1, 0] > 0.9


def _doorway(half_width=0.275):
    """A wall across the way at x = 1.5 with a gap whose edges are at y = ±half_width."""
    return np.r_[_wall(1.5, 1.5, half_width, 2.5), _wall(1.5, 1.5, -half_width, -2.5)]


def test_a_narrow_doorway_opens_only_under_modulation_and_the_speed_drops():
    door = _doorway()  # gap 0.55 m: wider than the robot (0.36 m), narrower than 2 × the default clearance (0.56 m)
    goal = np.array([2.5, 0.0])
    planner = FalcoPlanner(CFG, 90.0)
    fixed = planner.plan(door, goal, DEFAULT)
    assert fixed.status != "path" or fixed.path[:, 0].max() < 1.5 - CFG.robot_radius_m  # cannot pass at S0
    params, g_c, g_d = modulate(0.1, 0.0, 0.8, CFG, ModulationConfig())  # a waypoint 0.1 m from obstacles
    assert g_c == pytest.approx(0.875) and g_d == 0.0
    assert params.scale < CFG.scale_s0 and params.tolerance > CFG.tolerance_n0
    assert params.speed_mps < CFG.speed_v0_mps
    planner.reset()
    modulated = planner.plan(door, goal, params)
    assert modulated.status == "path" and modulated.levels == 1
    np.testing.assert_allclose(modulated.path[:, 1], 0.0, atol=0.05)  # straight through the gap


def test_modulation_equations_hand_values():
    m, p = ModulationConfig(), PlannerConfig()
    assert modulation_factors(0.8, 0.0, 0.8, 0.5) == (0.0, 0.0)
    assert modulation_factors(0.4, 0.25, 0.8, 0.5) == (0.5, 0.5)
    assert modulation_factors(0.0, 9.0, 0.8, 0.5) == (1.0, 1.0)
    params, _, _ = modulate(0.4, 0.5 * m.delta_ref_m, 0.8, p, m)  # g_c = g_δ = 0.5
    assert params.scale == pytest.approx(p.scale_s0 - 0.5 * (p.scale_s0 - m.scale_min))
    assert params.tolerance == round(p.tolerance_n0 + 0.5 * (m.tolerance_max - p.tolerance_n0))
    assert params.horizon_m == pytest.approx(p.horizon_r0_m - 0.5 * (p.horizon_r0_m - m.horizon_min_m))
    assert params.speed_mps == pytest.approx(p.speed_v0_mps - 0.5 * (p.speed_v0_mps - m.speed_min_mps))
    fixed, _, _ = modulate(0.1, 1.0, 0.8, p, ModulationConfig(enabled=False))
    assert fixed == default_params(p)


def test_wall_ahead_and_goal_behind_turns_instead_of_entering_unseen_space():
    wall = _wall(1.0, 1.0, -2.0, 2.0)
    planner = FalcoPlanner(CFG, 90.0)
    behind = planner.plan(wall, np.array([-2.0, 0.5]), DEFAULT)
    assert behind.status == "turn" and len(behind.path) == 0
    command = PathFollower(CFG, 0.2).command(behind, np.array([-2.0, 0.5]))
    assert command.v_mps == 0.0 and command.omega_radps > 0  # turns left, toward the goal
    beyond = planner.plan(wall, np.array([3.0, 0.0]), DEFAULT)  # straight through the wall
    assert beyond.status == "path"  # a short path short of the wall: it stays in view and off the wall
    assert _min_distance(beyond.path, wall) > CFG.robot_radius_m
    bearings = np.degrees(np.arctan2(beyond.path[1:, 1], beyond.path[1:, 0]))
    assert np.abs(bearings).max() <= 45.0


def test_edge_cases_are_safe():
    planner = FalcoPlanner(CFG, 90.0)
    empty = planner.plan(np.zeros((0, 3)), np.array([2.0, 0.0]), DEFAULT)
    assert empty.status == "path" and empty.rotation_deg == 0.0
    nan_points = np.array([[np.nan, 0.0, 0.3], [1.0, np.inf, 0.3]])
    with pytest.raises(ValueError, match="obstacle point 0 is not finite"):
        planner.plan(nan_points, np.array([2.0, 0.0]), DEFAULT)
    with pytest.raises(ValueError, match="numeric array, got list"):
        planner.plan([[1.0, 0.0, 0.3]], np.array([2.0, 0.0]), DEFAULT)
    assert planner.plan(np.zeros((0, 3)), np.array([0.02, 0.0]), DEFAULT).status == "arrived"
    assert planner.plan(np.zeros((0, 3)), np.array([np.nan, 0.0]), DEFAULT).status == "invalid"
    everywhere = np.array([(x, y, 0.3) for x in np.arange(0.3, 3.5, 0.05) for y in np.arange(-3, 3, 0.05)])
    blocked = planner.plan(everywhere, np.array([2.0, 0.0]), DEFAULT)
    assert blocked.status == "blocked" and blocked.levels > 1 and "blocked" in blocked.reason
    follower = PathFollower(CFG, 0.2)
    follower.sent(Command(0.4, 0.2))  # driving a left arc of curvature 0.5 /m
    braking = follower.command(blocked, np.array([2.0, 0.0]))  # the way ahead is shut: brake along that arc first
    assert braking.v_mps == pytest.approx(0.4 - CFG.max_accel_mps2 * 0.2)
    assert braking.omega_radps == pytest.approx(0.5 * braking.v_mps)
    arrived = follower.command(planner.plan(np.zeros((0, 3)), np.array([0.02, 0.0]), DEFAULT), np.array([0.02, 0.0]))
    assert arrived.omega_radps == 0.0 and arrived.v_mps < braking.v_mps
    follower.reset()
    escape = follower.command(blocked, np.array([1.0, -1.0]))  # stopped: turn in place toward the open side
    assert escape.v_mps == 0.0 and np.sign(escape.omega_radps) == blocked.escape_sign


@pytest.mark.parametrize("seed", range(5))
def test_never_a_path_it_found_blocked(seed):
    """With N = 1 no obstacle point may lie within the clearance of the chosen segment (up to one cell)."""
    rng = np.random.default_rng(seed)
    points = np.column_stack([rng.uniform(0.4, 3.5, 60), rng.uniform(-2.5, 2.5, 60), np.full(60, 0.3)])
    planner = FalcoPlanner(CFG, 90.0)
    params = PlannerParams(1.0, 1, 3.0, 0.5)
    plan = planner.plan(points, np.array([2.5, rng.uniform(-1, 1)]), params)
    assert plan.status == "path"  # these five clutters leave a way through
    near = points[np.hypot(points[:, 0], points[:, 1]) < plan.params.horizon_m]
    assert len(near) > 0
    assert _min_distance(plan.path, near) > planner.clearance_m(plan.params.scale) - CFG.cell_m * math.sqrt(2)


def test_a_point_within_the_clearance_beside_the_robot_blocks_only_the_paths_toward_it():
    planner = FalcoPlanner(CFG, 90.0)
    jamb = np.array([[0.0, 0.25, 0.5]])  # 0.25 m to the left: within the 0.28 m clearance of the robot itself
    plan = planner.plan(jamb, np.array([2.0, 0.0]), PlannerParams(1.0, 1, 3.0, 0.5))
    assert plan.status == "path" and plan.levels == 1  # the full clearance would block every path, for good
    free = plan.lookup.samples[plan.free]
    assert np.linalg.norm(free - jamb[0, :2], axis=-1).min() >= 0.25 - 1e-6  # none comes nearer to it than now
    toward = plan.lookup.samples[~plan.free & plan.lookup.in_view]
    assert (np.linalg.norm(toward - jamb[0, :2], axis=-1).min(axis=1) < 0.25).all()


def test_a_point_within_the_clearance_straight_ahead_blocks_every_path_in_view():
    planner = FalcoPlanner(CFG, 90.0)
    plan = planner.plan(np.array([[0.25, 0.0, 0.5]]), np.array([2.0, 0.0]), PlannerParams(1.0, 1, 3.0, 0.5))
    assert plan.status == "blocked"  # every path into the view starts toward it


@pytest.mark.parametrize("seed", range(3))
def test_the_approach_count_matches_the_distances(seed):
    """s·p > |s|²/2 is |s − p| < |p|: the count of near points a path comes nearer to, against brute force."""
    from egonav.planner.falco import _approaching

    rng = np.random.default_rng(seed)
    lookup = FalcoPlanner(CFG, 90.0).lookup(1.0)
    radius, angle = rng.uniform(0.19, 0.27, 8), rng.uniform(-math.pi, math.pi, 8)
    near = np.round(np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]), 3)
    distance = np.linalg.norm(lookup.samples[:, :, None, :] - near[None, None], axis=-1).min(axis=1)  # (paths, 8)
    expected = (distance < np.hypot(near[:, 0], near[:, 1]) - 1e-5).sum(axis=1)
    np.testing.assert_array_equal(_approaching(lookup, near), expected)


def test_hysteresis_keeps_the_last_group_on_a_near_tie():
    planner = FalcoPlanner(CFG, 90.0)
    first = planner.plan(np.zeros((0, 3)), np.array([2.0, 0.05]), DEFAULT)
    again = planner.plan(np.zeros((0, 3)), np.array([2.0, -0.05]), DEFAULT)  # the mirror image: a tie without memory
    assert (again.rotation_deg, again.group) == (first.rotation_deg, first.group)


def _at_bearing(deg: float, rho: float = 2.0) -> np.ndarray:
    return rho * np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


def test_a_turn_toward_the_waypoint_goes_on_until_it_is_well_inside_the_view():
    # 90° camera, 3° margin: the view's limit is 42°, and a turn ends 15° inside it, below 27°
    fresh = FalcoPlanner(CFG, 90.0)
    assert fresh.plan(np.zeros((0, 3)), _at_bearing(35.0), DEFAULT).status == "path"
    turning = FalcoPlanner(CFG, 90.0)
    assert turning.plan(np.zeros((0, 3)), _at_bearing(50.0), DEFAULT).status == "turn"
    assert turning.plan(np.zeros((0, 3)), _at_bearing(35.0), DEFAULT).status == "turn"
    assert turning.plan(np.zeros((0, 3)), _at_bearing(-28.0), DEFAULT).status == "turn"
    assert turning.plan(np.zeros((0, 3)), _at_bearing(26.0), DEFAULT).status == "path"
    assert turning.plan(np.zeros((0, 3)), _at_bearing(35.0), DEFAULT).status == "path"  # entering needs 42°


def test_follower_turns_then_drives_within_limits():
    planner = FalcoPlanner(CFG, 90.0)
    plan = planner.plan(np.zeros((0, 3)), np.array([2.0, 0.8]), DEFAULT)
    follower = PathFollower(CFG, 0.2)
    commands = [follower.command(plan, np.array([2.0, 0.8])) for _ in range(10)]
    assert all(0 <= c.v_mps <= DEFAULT.speed_mps + 1e-9 for c in commands)
    assert all(abs(b.v_mps - a.v_mps) <= CFG.max_accel_mps2 * 0.2 + 1e-9 for a, b in zip(commands, commands[1:]))
    assert commands[0].omega_radps > 0 and abs(commands[0].omega_radps) <= CFG.max_yaw_rate_radps


def test_follower_slows_for_a_stop_at_the_path_end_only():
    waypoint = np.array([0.25, 0.0])  # a near waypoint straight ahead: the path is about 0.25 m long
    plan = FalcoPlanner(CFG, 90.0).plan(np.zeros((0, 3)), waypoint, DEFAULT)
    remaining = float(np.linalg.norm(np.diff(plan.path, axis=0), axis=1).sum())
    unlimited = dataclasses.replace(CFG, max_accel_mps2=10.0)  # the target speed at once
    stopping, passing = PathFollower(unlimited, 0.2), PathFollower(unlimited, 0.2)
    v_stop = stopping.command(plan, waypoint).v_mps
    v_pass = passing.command(plan, waypoint, stop_at_end=False).v_mps
    assert v_pass == pytest.approx(DEFAULT.speed_mps, rel=0.01)  # straight ahead: cos² err = 1, nothing to stop for
    assert v_stop == pytest.approx(DEFAULT.speed_mps * remaining / CFG.slow_down_m, rel=0.01)


def test_a_near_predicted_waypoint_is_a_direction_not_an_arrival():
    planner, near = FalcoPlanner(CFG, 90.0), np.array([0.06, 0.02])  # within the 0.1 m arrival radius
    assert planner.plan(np.zeros((0, 3)), near, DEFAULT).status == "arrived"
    onward = planner.plan(np.zeros((0, 3)), near, DEFAULT, stop_at_waypoint=False)
    assert onward.status == "path"
    end = onward.path[-1]
    assert np.hypot(*end) == pytest.approx(CFG.arrival_radius_m, abs=0.011)  # cut at the radius, 1 cm samples
    assert abs(math.atan2(end[1], end[0]) - math.atan2(near[1], near[0])) < math.radians(10)


def test_obstacle_cloud_drops_floor_and_ceiling_and_voxelises():
    from egonav.geometry import CameraMount, PinholeCamera

    camera = PinholeCamera.from_fov(64, 48, 90.0)
    mount = CameraMount(height_m=0.88, pitch_down_deg=0.0)
    depth = np.full((48, 64), 2.0, np.float32)  # a wall 2 m ahead, floor to ceiling in view
    cloud = obstacle_cloud(depth, camera, mount, CFG)
    assert (cloud[:, 2] > CFG.min_height_m).all() and (cloud[:, 2] < CFG.max_height_m + CFG.cell_m).all()
    assert np.allclose(cloud[:, 0], 2.025, atol=0.03)
    assert len(np.unique(np.floor(cloud / CFG.cell_m), axis=0)) == len(cloud)  # one point per voxel


def test_floor_without_depth_is_unknown_not_free():
    from egonav.geometry import CameraMount, PinholeCamera

    camera = PinholeCamera.from_fov(64, 48, 90.0)
    mount = CameraMount(height_m=0.88, pitch_down_deg=0.0)
    blind = obstacle_cloud(np.full((48, 64), np.nan, np.float32), camera, mount, CFG)
    reach = np.hypot(blind[:, 0], blind[:, 1])
    # the lowest sampled row (46 of 48, stride 2) looks 34.5° down: the floor at 0.88 m / tan(34.5°) = 1.28 m
    # (to a voxel); the cloud keeps the square of half-width R0
    assert reach.min() == pytest.approx(1.28, abs=0.05) and np.abs(blind[:, :2]).max() <= CFG.horizon_r0_m
    assert ((blind[:, 2] > CFG.min_height_m) & (blind[:, 2] < CFG.max_height_m)).all()
    plan = FalcoPlanner(CFG, 90.0).plan(blind, np.array([2.0, 0.0]), DEFAULT)  # retracts short of the unknown
    assert plan.status == "path" and plan.params.horizon_m < CFG.horizon_r0_m
    assert np.hypot(plan.path[:, 0], plan.path[:, 1]).max() < reach.min()
    for invalid in (0.0, np.inf):  # the ROS conventions for "no reading" count the same
        same = obstacle_cloud(np.full((48, 64), invalid, np.float32), camera, mount, CFG)
        np.testing.assert_array_equal(same, blind)
