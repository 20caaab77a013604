"""The ``bayes`` and ``odometry`` trackers, hand-checked."""

import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.localization import (
    TRACKERS,
    BayesTracker,
    LocalizationConfig,
    Motion,
    OdometryTracker,
    TopologicalBayesFilter,
)
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.vpr.matching import NodeDescriptors

RGB = np.zeros((16, 16, 3), np.uint8)


def _chain(descriptors: np.ndarray, spacing: float = 0.25, xy: np.ndarray | None = None) -> TopoMap:
    """A chain of nodes at ``xy`` (default: along +x, ``spacing`` apart), one view per node facing +x."""
    n = len(descriptors)
    views = tuple(MapView(RGB, None, 0, i, 0.0, yaw=0.0) for i in range(n))
    if xy is None:
        xy = np.column_stack([np.arange(n) * spacing, np.zeros(n)])
    poses = np.column_stack([xy, np.zeros(n)])
    edges = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    return TopoMap(poses, views, np.arange(n), edges, DescriptorSet("test", np.asarray(descriptors, np.float32)))


# --------------------------------------------------------------------------------------------- bayes


def test_bayes_filter_beliefs_on_six_orthogonal_nodes_by_hand():
    # d = √2 everywhere but 0 at the matched node; numpy's quantiles of [0, √2 ×5]: Q2.5 = 0.125·√2,
    # Q97.5 = √2, so λ = ln 10 / (0.875·√2) and exp(−λ√2) = 10^(−8/7)
    f = TopologicalBayesFilter(np.eye(6), delta=10)
    belief = f.initialize(np.eye(6)[2])
    assert f.lam == pytest.approx(np.log(10) / (0.875 * np.sqrt(2)))
    e = 10 ** (-8 / 7)
    assert belief == pytest.approx(np.array([e, e, 1, e, e, e]) / (1 + 5 * e))
    assert belief[2] == pytest.approx(0.7353791, abs=1e-7)
    # predict: node n collects n−1, n, n+1; the ends are mirrored (node 0: 2·b0 + b1, node 5: b4 + 2·b5)
    b = belief
    predicted = np.array([2 * b[0] + b[1], b[0] + b[1] + b[2], b[1] + b[2] + b[3], b[2] + b[3] + b[4],
                          b[3] + b[4] + b[5], b[4] + 2 * b[5]])
    index, posterior = f.update(np.eye(6)[3])
    expected = predicted * np.array([e, e, e, 1, e, e])
    assert index == 3
    assert posterior == pytest.approx(expected / expected.sum())
    assert posterior == pytest.approx([0.01146572, 0.06074901, 0.06074901, 0.84410482, 0.01146572, 0.01146572], abs=1e-7)


def test_bayes_prediction_keeps_an_end_nodes_mass_twice_and_gives_its_neighbour_once():
    f = TopologicalBayesFilter(np.eye(4))
    f.initialize(np.eye(4)[0])
    f.belief = np.array([1.0, 0.0, 0.0, 0.0])
    assert f.predicted() == pytest.approx([2.0, 1.0, 0.0, 0.0])
    f.belief = np.array([0.0, 0.0, 0.0, 1.0])
    assert f.predicted() == pytest.approx([0.0, 0.0, 1.0, 2.0])


def test_bayes_forward_window_empties_the_first_nodes():
    # steps 1 … 2 (lower 1, upper 3): node n collects n−2 and n−1; nothing reaches node 0
    f = TopologicalBayesFilter(np.eye(5), window_lower=1, window_upper=3)
    f.initialize(np.eye(5)[0])
    f.belief = np.array([0.0, 1.0, 0.0, 0.0, 0.0])
    assert f.predicted() == pytest.approx([0.0, 0.0, 1.0, 1.0, 0.0])


def test_bayes_filter_refuses_bad_input():
    f = TopologicalBayesFilter(np.eye(3))
    with pytest.raises(RuntimeError, match="initialize"):
        f.update(np.eye(3)[0])
    with pytest.raises(ValueError, match="shape"):
        f.initialize(np.ones(4))
    with pytest.raises(ValueError, match="NaN"):
        f.initialize(np.full(3, np.nan))
    with pytest.raises(ValueError, match="empty"):
        TopologicalBayesFilter(np.eye(3), window_lower=2, window_upper=2)


def test_bayes_tracker_follows_the_views_along_the_path():
    basis = np.linalg.qr(np.random.default_rng(0).standard_normal((32, 32)))[0][:12].astype(np.float32)
    topomap = _chain(basis)
    tracker = TRACKERS.make("bayes", np.arange(12), NodeDescriptors(topomap, "test", 32), LocalizationConfig(),
                            topomap=topomap)
    assert isinstance(tracker, BayesTracker)
    steps = [tracker.step(basis[k]) for k in (0, 1, 2, 3, 4)]
    assert [s.m for s in steps] == [0, 1, 2, 3, 4] and not any(s.jump for s in steps)
    assert steps[-1].subgoal_index == 4 + LocalizationConfig().lookahead_nodes


# ------------------------------------------------------------------------------------------ odometry


def _odometry_tracker(descriptors: np.ndarray, xy: np.ndarray | None = None, **config) -> OdometryTracker:
    topomap = _chain(descriptors, xy=xy)
    nodes = NodeDescriptors(topomap, "test", descriptors.shape[1])
    return OdometryTracker(np.arange(len(descriptors)), nodes, LocalizationConfig(**config), topomap=topomap)


def _ahead(distance_m: float) -> Motion:
    return Motion(increment=Pose2D(distance_m, 0.0, 0.0), measured=True)


def _glance(k: int) -> Motion:
    """Turning on the spot, left and right by turns: every cycle a new view (keyframe_turn_rad 0.3)."""
    return Motion(increment=Pose2D(0.0, 0.0, 0.31 if k % 2 == 0 else -0.31), measured=True)


def test_odometry_moves_the_belief_where_the_views_say_nothing():
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (21, 1))  # every node looks alike
    tracker = _odometry_tracker(same, start_sigma_m=0.05)
    tracker.step(same[0])
    for _ in range(10):
        step = tracker.step(same[0], _ahead(0.1))
    assert tracker.along_m == pytest.approx(1.0, abs=0.05)
    assert step.m == 4 and step.pose.x == pytest.approx(1.0, abs=0.05) and not step.jump


def test_odometry_sideways_motion_is_a_lateral_offset_and_the_heading_turns():
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (21, 1))
    tracker = _odometry_tracker(same, lateral_decay_m=0.0)
    tracker.step(same[0])
    tracker.step(same[0], Motion(increment=Pose2D(0.0, 0.0, np.pi / 2), measured=True))
    step = tracker.step(same[0], _ahead(0.3))  # facing +y now: 0.3 m to the left of Γ
    assert tracker.lateral == pytest.approx(0.3) and step.pose.y == pytest.approx(0.3)
    assert step.pose.yaw == pytest.approx(np.pi / 2)


def test_odometry_a_robot_cutting_a_corner_progresses_along_both_segments():
    # Γ: 1 m along +x, then 1 m along +y. The robot drives 0.5 m, then straight to (1, 0.5): the nearest
    # point of Γ ends 1.5 m along it (the displacement's component along the first segment is only 1 m)
    leg = np.arange(0.0, 1.0, 0.25)
    xy = np.vstack([np.column_stack([leg, 0 * leg]), np.column_stack([1 + 0 * leg, leg]), [[1.0, 1.0]]])
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (len(xy), 1))
    tracker = _odometry_tracker(same, xy, start_sigma_m=0.05, lateral_decay_m=0.0)
    tracker.step(same[0])
    for _ in range(5):
        tracker.step(same[0], _ahead(0.1))
    tracker.step(same[0], Motion(increment=Pose2D(0.0, 0.0, np.pi / 4), measured=True))
    for _ in range(5):
        step = tracker.step(same[0], _ahead(np.hypot(0.5, 0.5) / 5))
    assert tracker.along_m == pytest.approx(1.5, abs=0.05)
    assert (step.pose.x, step.pose.y) == pytest.approx((1.0, 0.5), abs=0.05)


def test_odometry_views_pull_the_belief_to_the_matching_node():
    basis = np.linalg.qr(np.random.default_rng(1).standard_normal((32, 32)))[0][:16].astype(np.float32)
    tracker = _odometry_tracker(basis)
    tracker.step(basis[0])
    for k in range(6):  # the odometry says the robot turns on the spot, the views say node 2
        step = tracker.step(basis[2], _glance(k))
    assert step.m == 2


def test_odometry_the_same_view_while_standing_still_is_not_new_evidence():
    basis = np.linalg.qr(np.random.default_rng(1).standard_normal((32, 32)))[0][:16].astype(np.float32)
    tracker = _odometry_tracker(basis)
    tracker.step(basis[0])
    for _ in range(6):
        step = tracker.step(basis[2], _ahead(0.0))
    assert step.m == 0


def test_odometry_turning_back_and_forth_shows_no_new_view():
    basis = np.linalg.qr(np.random.default_rng(1).standard_normal((32, 32)))[0][:16].astype(np.float32)
    tracker = _odometry_tracker(basis)
    tracker.step(basis[0])
    for k in range(8):  # ±0.2 rad: never 0.3 rad (net) from where the views last weighed the belief
        step = tracker.step(basis[2], Motion(increment=Pose2D(0.0, 0.0, 0.2 if k % 2 == 0 else -0.2), measured=True))
    assert step.m == 0


def test_odometry_belief_collapses_after_contradicting_cycles():
    basis = np.linalg.qr(np.random.default_rng(2).standard_normal((32, 32)))[0][:16].astype(np.float32)
    tracker = _odometry_tracker(basis, start_sigma_m=0.05, collapse_cycles=3)
    tracker.step(basis[0])
    steps = [tracker.step(basis[14], _glance(k)) for k in range(3)]  # 3.5 m away: the motion cannot get there
    assert [s.jump for s in steps] == [False, False, True]


def test_odometry_arrival_is_the_pose_estimate_near_the_goal_node():
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (9, 1))  # Γ of 2 m
    tracker = _odometry_tracker(same, start_sigma_m=0.05, arrival_radius_m=0.3)
    tracker.step(same[0])
    for _ in range(16):
        step = tracker.step(same[0], _ahead(0.1))
    assert not step.reached_goal  # 1.6 m driven, 0.4 m to go
    step = tracker.step(same[0], _ahead(0.15))
    assert step.reached_goal


@pytest.mark.parametrize("arrival, reached", [("registration", True), ("tracker", False)])
def test_odometry_arrival_at_the_last_node_is_left_to_the_registration(arrival, reached):
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (9, 1))  # Γ of 2 m
    tracker = _odometry_tracker(same, start_sigma_m=0.05, arrival_radius_m=0.3, lateral_decay_m=0.0, arrival=arrival)
    tracker.step(same[0])
    tracker.step(same[0], Motion(increment=Pose2D(0.0, 0.4, 0.0), measured=True))  # 0.4 m beside Γ
    for _ in range(20):
        step = tracker.step(same[0], _ahead(0.1))  # along Γ to its end, still 0.4 m beside the goal node
    assert step.m == 8 and step.pose.distance_to(Pose2D(2.0, 0.0, 0.0)) > 0.3
    assert step.reached_goal is reached


def test_odometry_tracker_needs_the_map():
    same = np.tile(np.eye(4, dtype=np.float32)[:1], (3, 1))
    nodes = NodeDescriptors(_chain(same), "test", 4)
    with pytest.raises(ValueError, match="topomap"):
        OdometryTracker(np.arange(3), nodes, LocalizationConfig())
