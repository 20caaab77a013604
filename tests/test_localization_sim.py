"""Localization on simulator renderings: window tracking along Γ and recovery from a planted jump."""

import numpy as np
import pytest

from egonav.localization import LocalizationConfig, PathTracker, SequenceLocalizer
from egonav.sim.collect import collect_map
from egonav.sim.layouts import generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.matching import NodeDescriptors, describe_map

ROBOT = RobotConfig(width_px=160, height_px=120)


@pytest.fixture(scope="module")
def world():
    scene = generate_scene("apartment", 2)
    renderer = MujocoRenderer(scene, ROBOT)
    topomap = collect_map(scene, ROBOT, renderer=renderer)
    backend = make_descriptor(VprConfig())
    topomap = topomap.with_descriptors(describe_map(topomap, backend))
    ends = np.argsort(np.linalg.norm(topomap.poses[:, :2] - topomap.poses[0, :2], axis=1))[-1]
    path = topomap.shortest_path(0, int(ends))
    return scene, renderer, topomap, backend, path


def _traversal(topomap, path, offset_m):
    """Query poses between consecutive Γ nodes (two per edge), offset to the left of the route."""
    xy = topomap.poses[path, :2]
    poses = []
    for a, b, yaw in zip(xy[:-1], xy[1:], topomap.poses[path[:-1], 2]):
        for f in (0.0, 0.5):
            p = a + f * (b - a)
            poses.append((p[0] - np.sin(yaw) * offset_m, p[1] + np.cos(yaw) * offset_m, yaw))
    return np.array(poses)


def test_window_tracking_stays_within_one_node(world):
    scene, renderer, topomap, backend, path = world
    renderer.set_lighting(Lighting.shifted())
    try:
        tracker = PathTracker(path, NodeDescriptors(topomap, backend.name, backend.dim), LocalizationConfig())
        errors = []
        for pose in _traversal(topomap, path, offset_m=0.1):
            step = tracker.step(backend.describe([renderer.render(pose).rgb])[0])
            true_index = int(np.argmin(np.linalg.norm(topomap.poses[path, :2] - pose[:2], axis=1)))
            errors.append(abs(step.m - true_index))
    finally:
        renderer.set_lighting(Lighting())
    within_one = np.mean(np.array(errors) <= 1)
    assert within_one >= 0.8, f"only {within_one:.0%} of steps within ±1 node"


def test_planted_jump_triggers_recovery_that_finds_the_right_node(world):
    scene, renderer, topomap, backend, path = world
    nodes = NodeDescriptors(topomap, backend.name, backend.dim)
    cfg = LocalizationConfig()
    tracker = PathTracker(path, nodes, cfg)
    poses = _traversal(topomap, path, offset_m=0.0)
    for pose in poses[:30]:
        tracker.step(backend.describe([renderer.render(pose).rgb])[0])
    spurious = topomap.descriptors.vectors[topomap.views_of(int(path[tracker.m + 6]))[0]]
    assert tracker.step(spurious).jump
    # backtracking: the robot retraces the last 8 query poses in reverse, facing forward
    keyframes = backend.describe([renderer.render(p).rgb for p in poses[29:21:-1]])
    match = SequenceLocalizer(topomap, nodes, cfg).match(keyframes)
    true_node = int(np.argmin(np.linalg.norm(topomap.poses[:, :2] - poses[22, :2], axis=1)))
    hops = len(topomap.shortest_path(match.node, true_node)) - 1
    assert hops <= 1, (match, true_node)
