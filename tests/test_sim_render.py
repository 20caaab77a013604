import os
import subprocess
import sys

import numpy as np
import pytest

from egonav.sim.freespace import disk_hits_boxes
from egonav.sim.layouts import generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Box, Scene, Semantic

PLAIN = {"kind": "floor-tile", "colors": [[200, 30, 30], [30, 200, 30]], "seed": 1}


def _wall_scene(distance_to_face: float = 2.95) -> Scene:
    boxes = (Box((0, 0, -0.01), (6, 6, 0.01), 0.0, Semantic.FLOOR, "m"),
             Box((distance_to_face + 0.05, 0, 1.3), (0.05, 6, 1.3), 0.0, Semantic.WALL, "m"))
    return Scene("test", 0, boxes, np.array([[-6, -6, 6, 6]]), np.array([[-6, -6, 6, 6]]), {"m": PLAIN})


@pytest.fixture(scope="module")
def wall_renderer():
    return MujocoRenderer(_wall_scene(), RobotConfig(width_px=65, height_px=49, max_depth_m=10.0, camera_pitch_down_deg=0.0))


def test_depth_is_exact_planar_depth(wall_renderer):
    view = wall_renderer.render(np.zeros(3))
    assert view.depth.dtype == np.float32
    assert view.depth[24, 32] == pytest.approx(2.95, abs=1e-4)
    assert view.depth[24, 0] == pytest.approx(2.95, abs=1e-4)  # planar, not ray length
    # bottom row sees the floor: camera 0.88 m up, ray 24 px below the axis at fy = 32.5 px
    assert view.depth[48, 32] == pytest.approx(0.88 * 32.5 / 24, abs=1e-3)


def test_labels_follow_semantic_classes(wall_renderer):
    view = wall_renderer.render(np.zeros(3))
    assert view.labels[24, 32] == Semantic.WALL
    assert view.labels[48, 32] == Semantic.FLOOR
    assert view.labels[0, 32] == Semantic.NONE  # no ceiling in this scene
    assert np.isnan(view.depth[view.labels == Semantic.NONE]).all()


def test_a_render_without_labels_skips_them_and_keeps_the_images(wall_renderer):
    full, plain = wall_renderer.render(np.zeros(3)), wall_renderer.render(np.zeros(3), labels=False)
    assert plain.labels is None and full.labels is not None
    assert np.array_equal(plain.rgb, full.rgb) and np.array_equal(plain.depth, full.depth, equal_nan=True)


def test_turning_away_from_the_wall_sees_nothing_within_range():
    renderer = MujocoRenderer(_wall_scene(), RobotConfig(width_px=32, height_px=24, max_depth_m=5.0, camera_pitch_down_deg=0.0))
    view = renderer.render(np.array([0.0, 0.0, np.pi]))
    assert np.isnan(view.depth[:10]).all()  # above the horizon: wall is behind, floor ends at 6 m > 5 m range


def test_lighting_changes_colour_not_geometry(wall_renderer):
    a = wall_renderer.render(np.zeros(3))
    wall_renderer.set_lighting(Lighting.shifted())
    b = wall_renderer.render(np.zeros(3))
    wall_renderer.set_lighting(Lighting())
    assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() > 5
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.labels, b.labels)


HASH_SCRIPT = """
import hashlib, numpy as np
from egonav.sim.layouts import generate_scene
from egonav.sim.render import MujocoRenderer
from egonav.sim.robot import RobotConfig
r = MujocoRenderer(generate_scene('apartment', 1), RobotConfig(width_px=80, height_px=60))
h = hashlib.sha1()
for pose in ([2.0, 2.0, 0.3], [6.0, 2.0, 2.0], [2.0, 6.0, -1.0]):
    v = r.render(np.array(pose))
    h.update(v.rgb.tobytes()); h.update(v.depth.tobytes()); h.update(v.labels.tobytes())
print(h.hexdigest())
"""


def test_same_seed_gives_bit_identical_images_in_two_processes():
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    digests = {subprocess.run([sys.executable, "-c", HASH_SCRIPT], capture_output=True, text=True, env=env,
                              check=True).stdout.strip() for _ in range(2)}
    assert len(digests) == 1 and len(digests.pop()) == 40


def test_exact_collision_test_agrees_with_mujoco_contacts():
    scene = generate_scene("office", 0)
    robot = RobotConfig(width_px=32, height_px=24)
    renderer = MujocoRenderer(scene, robot)
    boxes = scene.footprints(0.02, robot.height_m)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = scene.bounds
    poses = np.column_stack([rng.uniform(x0, x1, 400), rng.uniform(y0, y1, 400), rng.uniform(-3, 3, 400)])
    exact = disk_hits_boxes(poses[:, :2], robot.radius_m, *boxes)
    mujoco_hits = np.array([renderer.contact_count(p) > 0 for p in poses])
    assert exact.any() and (~exact).any()
    np.testing.assert_array_equal(mujoco_hits, exact)


def test_a_freed_renderer_does_not_break_the_next_one():
    scene = _wall_scene()
    first = MujocoRenderer(scene, RobotConfig(width_px=32, height_px=24))
    expected = first.render(np.zeros(3)).depth
    second = MujocoRenderer(scene, RobotConfig(width_px=64, height_px=48))
    del first  # freeing the first renderer's GL objects must not touch the second's buffers
    view = second.render(np.zeros(3))
    assert np.nanmean(view.depth) == pytest.approx(np.nanmean(expected), rel=0.05)
    assert view.rgb.mean() > 10


def test_unavailable_gl_backend_names_what_was_tried():
    script = ("from egonav.sim.render import MujocoRenderer, GLUnavailableError\n"
              "from tests.test_sim_render import _wall_scene\n"
              "from egonav.sim.robot import RobotConfig\n"
              "try:\n    MujocoRenderer(_wall_scene(), RobotConfig(width_px=16, height_px=12))\n"
              "except GLUnavailableError as e:\n    print(e)\n")
    env = {**os.environ, "MUJOCO_GL": "glfw", "DISPLAY": ""}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                         cwd=os.path.dirname(os.path.dirname(__file__)), timeout=300).stdout
    assert "MUJOCO_GL='glfw'" in out
    assert "tried MUJOCO_GL=egl: works" in out and "Set MUJOCO_GL=egl" in out


def test_pitched_camera_depth_agrees_with_back_projection():
    from egonav.geometry import depth_to_points_base

    robot = RobotConfig(width_px=65, height_px=49, camera_pitch_down_deg=20.0)
    view = MujocoRenderer(_wall_scene(), robot).render(np.zeros(3))
    points = depth_to_points_base(view.depth, robot.camera(), robot.mount())
    floor = view.labels == Semantic.FLOOR
    wall = view.labels == Semantic.WALL
    assert floor.sum() > 100 and wall.sum() > 100
    np.testing.assert_allclose(points[floor][:, 2], 0.0, atol=2e-3)  # floor points lie on z = 0
    np.testing.assert_allclose(points[wall][:, 0], 2.95, atol=2e-3)  # wall face at x = 2.95
