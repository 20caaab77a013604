import numpy as np
import pytest

from egonav.geometry import Pose2D
from egonav.localization import ClosedLoopRecovery, LocalizationConfig, PathTracker, Recovery, SequenceLocalizer
from egonav.observation import Command
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.trace import Phase
from egonav.vpr.base import DescriptorMismatchError
from egonav.vpr.matching import NodeDescriptors

RGB = np.zeros((16, 16, 3), np.uint8)


def _chain_map(descriptors: np.ndarray, extra_views: dict[int, np.ndarray] | None = None) -> TopoMap:
    """A straight chain of nodes 0.25 m apart, one view each (plus optional extra views)."""
    n = len(descriptors)
    view_node = list(range(n))
    vectors = list(descriptors)
    for node, vec in (extra_views or {}).items():
        view_node.append(node)
        vectors.append(vec)
    views = tuple(MapView(RGB, None, 0, i, 0.0) for i in range(len(view_node)))
    poses = np.column_stack([np.arange(n) * 0.25, np.zeros(n), np.zeros(n)])
    edges = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    d = DescriptorSet("test", np.asarray(vectors, dtype=np.float32))
    return TopoMap(poses, views, np.array(view_node), edges, d)


def _basis(n: int, dim: int = 64, seed: int = 0) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((dim, dim)))
    return q[:n].astype(np.float32)


@pytest.fixture
def tracker():
    topomap = _chain_map(_basis(20))
    nodes = NodeDescriptors(topomap, "test", 64)
    return PathTracker(np.arange(20), nodes, LocalizationConfig()), topomap


def test_tracker_advances_and_sets_the_subgoal_ahead(tracker):
    t, topomap = tracker
    step = t.step(topomap.descriptors.vectors[3])
    assert (step.m_raw, step.m, step.subgoal_index) == (3, 3, 3 + LocalizationConfig().lookahead_nodes) and not step.jump
    assert step.similarity == pytest.approx(1.0)


def test_tracker_clamps_backward_matches(tracker):
    t, topomap = tracker
    t.step(topomap.descriptors.vectors[4])
    step = t.step(topomap.descriptors.vectors[2])
    assert step.m_raw == 2 and step.m == 4


def test_a_jump_beyond_j_max_is_detected_and_not_followed(tracker):
    t, topomap = tracker
    t.step(topomap.descriptors.vectors[2])
    ok = t.step(topomap.descriptors.vectors[6])  # +4 = j_max: allowed
    assert not ok.jump and ok.m == 6
    bad = t.step(topomap.descriptors.vectors[11])  # +5: a jump
    assert bad.jump and bad.m_raw == 11 and bad.m == 6


def test_window_reaches_past_j_max_and_stops_at_the_goal(tracker):
    t, topomap = tracker
    assert t.window() == (0, 8)
    t.m = 17
    assert t.window() == (15, 19)
    step = t.step(topomap.descriptors.vectors[19])
    assert step.reached_goal and step.subgoal_index == 19


def test_without_filtering_the_index_follows_the_raw_match():
    topomap = _chain_map(_basis(20))
    cfg = LocalizationConfig(filtering=False, recovery=False, window_ahead_nodes=2)
    t = PathTracker(np.arange(20), NodeDescriptors(topomap, "test", 64), cfg, start_index=5)
    assert t.step(topomap.descriptors.vectors[3]).m == 3  # PlaceNav: no clamp


def test_multi_view_nodes_match_by_their_best_view():
    base = _basis(6)
    topomap = _chain_map(base[:5], extra_views={2: base[5]})
    nodes = NodeDescriptors(topomap, "test", 64)
    sims = nodes.similarity(base[5])
    assert int(np.argmax(sims)) == 2 and sims[2] == pytest.approx(1.0)


def test_bad_queries_and_maps_are_refused(tracker):
    t, topomap = tracker
    with pytest.raises(ValueError, match="NaN"):
        t.step(np.full(64, np.nan, np.float32))
    with pytest.raises(DescriptorMismatchError, match="32 dimensions, the map's have 64"):
        t.step(np.zeros(32, np.float32))
    with pytest.raises(DescriptorMismatchError, match="backend 'test' \\(64-d\\).*'thumbnail-40x30-p5'"):
        NodeDescriptors(topomap, "thumbnail-40x30-p5", 1200)
    bare = TopoMap(topomap.poses, topomap.views, topomap.view_node, topomap.edges)
    with pytest.raises(DescriptorMismatchError, match="no descriptors"):
        NodeDescriptors(bare, "test", 64)
    with pytest.raises(ValueError, match="outside"):
        PathTracker(np.arange(20), NodeDescriptors(topomap, "test", 64), LocalizationConfig(), start_index=20)


def _aliased_chain(n=40, seed=1):
    """Nodes 10–15 look exactly like nodes 30–35 (perceptual aliasing); the rest are distinct."""
    vecs = _basis(n, dim=64, seed=seed)
    vecs[30:36] = vecs[10:16]
    return _chain_map(vecs)


def test_sequence_match_resolves_aliasing_by_its_past():
    topomap = _aliased_chain()
    nodes = NodeDescriptors(topomap, "test", 64)
    loc = SequenceLocalizer(topomap, nodes, LocalizationConfig())
    single = nodes.similarity(topomap.descriptors.vectors[13])
    assert single[13] == pytest.approx(single[33])  # one image cannot tell them apart
    match = loc.match(topomap.descriptors.vectors[6:14])  # drove 6 → 13
    assert match.node == 13 and match.accepted
    reverse = loc.match(topomap.descriptors.vectors[38:32:-1])  # backtracked 38 → 33
    assert reverse.node == 33 and reverse.accepted


def test_a_sequence_inside_the_aliased_stretch_is_ambiguous():
    topomap = _aliased_chain()
    loc = SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), LocalizationConfig())
    match = loc.match(topomap.descriptors.vectors[11:15])
    assert not match.accepted and match.node in (14, 34)


def test_sequence_localization_needs_a_real_map():
    topomap = _chain_map(_basis(1))
    with pytest.raises(ValueError, match="at least 2 nodes"):
        SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), LocalizationConfig())


def test_recovery_replays_commands_in_reverse_then_relocalizes():
    topomap = _aliased_chain()
    cfg = LocalizationConfig(backtrack_steps=3, sequence_keyframes=3, keyframe_spacing_m=0.25)
    loc = SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg)
    rec = Recovery(loc, cfg, control_period_s=1.0)
    for v in (0.1, 0.25, 0.25, 0.25):  # only the last 3 are kept
        rec.record(Command(v, 0.05))
    rec.start()
    d = topomap.descriptors.vectors
    steps = [rec.step(d[k]) for k in (9, 8, 7)]  # the robot moves back one node per replayed command
    assert [s.phase for s in steps] == [Phase.BACKTRACKING] * 3
    assert [(s.command.v_mps, s.command.omega_radps) for s in steps] == [(-0.25, -0.05)] * 3
    done = rec.step(d[6])
    assert done.phase is Phase.TRACKING and done.relocalized_node == 6
    assert rec.tries == 0  # a successful recovery resets its tries


def test_recovery_gives_up_after_its_tries_and_stops():
    topomap = _aliased_chain()
    cfg = LocalizationConfig(backtrack_steps=1, sequence_keyframes=2, max_sequence_keyframes=2, max_recovery_tries=1,
                             keyframe_spacing_m=0.25)
    loc = SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg)
    rec = Recovery(loc, cfg, control_period_s=1.0)
    rec.record(Command(0.25, 0.0))
    rec.start()
    d = topomap.descriptors.vectors
    rec.step(d[12])
    result = rec.step(d[12])  # two identical aliased keyframes: ambiguous, and no try left
    assert result.phase is Phase.FAILED and result.command == Command.stop()
    assert rec.step(d[13]).phase is Phase.FAILED


def test_a_backtrack_ends_where_the_way_back_is_not_clear():
    topomap = _aliased_chain()
    cfg = LocalizationConfig(backtrack_steps=3, sequence_keyframes=2, keyframe_spacing_m=0.1, creep_speed_mps=0.1)
    rec = Recovery(SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg), cfg, control_period_s=1.0)
    for v in (0.2, 0.2, 0.3):
        rec.record(Command(v, 0.1))
    rec.start()
    d = topomap.descriptors.vectors
    replayed = rec.step(d[14], room_behind_m=0.3)  # the newest command reverses 0.3 m: exactly the room there is
    assert replayed.phase is Phase.BACKTRACKING and replayed.command == Command(-0.3, -0.1)
    cut = rec.step(d[13], room_behind_m=0.15)  # the next would reverse 0.2 m into an obstacle 0.15 m behind
    assert cut.phase is Phase.RELOCALIZING and cut.command.v_mps >= 0.0
    assert not rec._buffer  # nothing more is replayed


def test_a_creep_turned_in_place_adds_no_keyframe_and_a_full_turn_gives_the_try_up():
    topomap = _aliased_chain()
    cfg = LocalizationConfig(backtrack_steps=1, sequence_keyframes=2, max_sequence_keyframes=4, max_recovery_tries=2,
                             keyframe_spacing_m=0.1, creep_speed_mps=0.1)
    rec = Recovery(SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg), cfg, control_period_s=1.0)
    rec.start()  # nothing buffered: straight to relocalizing, which creeps for a second keyframe
    d = topomap.descriptors.vectors
    for _ in range(6):  # 6 rad: less than a full turn
        assert rec.step(d[12]).command == rec.creep
        turn = rec.creep_instead(Command(0.0, 1.0))
        assert turn.phase is Phase.RELOCALIZING and turn.command == Command(0.0, 1.0)
    assert len(rec._keyframes) == 1  # the creeps that did not happen added no travel
    assert rec.step(d[12]).command == rec.creep and rec.tries == 1
    gave_up = rec.creep_instead(Command(0.0, -1.0))  # past 2π within the try: the next try begins
    assert gave_up.command == Command.stop() and rec.tries == 2


def test_a_creep_steered_along_a_free_path_counts_as_driven():
    topomap = _aliased_chain()
    cfg = LocalizationConfig(backtrack_steps=1, sequence_keyframes=4, keyframe_spacing_m=0.1, creep_speed_mps=0.1)
    rec = Recovery(SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg), cfg, control_period_s=1.0)
    rec.start()
    d = topomap.descriptors.vectors
    assert rec.step(d[12]).command == rec.creep
    assert rec.creep_instead(Command(0.1, 0.3)).command == Command(0.1, 0.3)
    rec.step(d[13])
    assert len(rec._keyframes) == 2  # 0.1 m driven: the next view is a keyframe


def _closed_loop(**config):
    topomap = _aliased_chain()
    cfg = LocalizationConfig(recovery_mode="closed-loop", keyframe_spacing_m=0.25, **config)
    loc = SequenceLocalizer(topomap, NodeDescriptors(topomap, "test", 64), cfg)
    return ClosedLoopRecovery(loc, cfg, control_period_s=1.0), topomap.descriptors.vectors


def test_closed_loop_recovery_drives_back_along_the_trail_with_planner_targets():
    rec, _ = _closed_loop()
    rec.record_pose(Pose2D(0.0, 0.0, 0.0), confident=True, node=5)  # the anchor
    for x in (0.3, 0.6, 0.9):
        rec.record_pose(Pose2D(x, 0.0, 0.0), confident=False, node=5)
    rec.start()
    d = np.zeros(64, np.float32)
    d[0] = 1.0
    first = rec.step(d, Pose2D(0.9, 0.0, 0.0))  # the newest trail pose is where the robot is: skipped
    assert first.phase is Phase.BACKTRACKING and first.command is None
    np.testing.assert_allclose(first.target, [-0.3, 0.0], atol=1e-9)  # 0.6 m along x: behind the robot
    turned = rec.step(d, Pose2D(0.6, 0.0, np.pi))  # turned around and reached x = 0.6
    np.testing.assert_allclose(turned.target, [0.3, 0.0], atol=1e-9)  # the next pose is ahead now
    np.testing.assert_allclose(rec.step(d, Pose2D(0.3, 0.0, np.pi)).target, [0.3, 0.0], atol=1e-9)  # the anchor
    at_anchor = rec.step(d, Pose2D(0.0, 0.0, np.pi))
    assert at_anchor.target is None and at_anchor.command.v_mps == 0.0 and at_anchor.command.omega_radps != 0.0
    facing = rec.step(d, Pose2D(0.0, 0.0, 0.05))  # facing the anchor's heading again: relocalize
    assert facing.phase is Phase.RELOCALIZING


def test_closed_loop_recovery_falls_back_to_the_anchor_when_the_sequence_stays_ambiguous():
    rec, d = _closed_loop(sequence_keyframes=2, max_sequence_keyframes=2)
    rec.record_pose(Pose2D(0.0, 0.0, 0.0), confident=True, node=7)
    rec.start()
    steps = [rec.step(d[12], Pose2D(0.0, 0.0, 0.0)) for _ in range(10)]  # aliased views: ambiguous
    done = next(s for s in steps if s.phase is Phase.TRACKING)
    assert done.relocalized_node == 7 and not done.match.accepted


def test_closed_loop_recovery_gives_up_after_its_time_limit():
    rec, d = _closed_loop(closed_loop_timeout_s=2.0, max_recovery_tries=1)
    rec.record_pose(Pose2D(0.0, 0.0, 0.0), confident=True, node=7)
    rec.record_pose(Pose2D(2.0, 0.0, 0.0), confident=False, node=7)
    rec.start()
    phases = [rec.step(d[3], Pose2D(2.0, 0.0, 0.0)).phase for _ in range(3)]  # never gets back
    assert phases[:2] == [Phase.BACKTRACKING] * 2 and phases[2] is Phase.FAILED
