"""The look of the simulator's scenes: materials, decor, lamps and camera effects, and that none of it
changes where the robot can drive."""

import hashlib

import numpy as np
import pytest

from egonav.sim.camera_effects import CameraEffects
from egonav.sim.episodes import EVAL_SCENES, TUNING_SCENES
from egonav.sim.freespace import disk_hits_boxes
from egonav.sim.layouts import FAMILIES, generate_scene
from egonav.sim.scene import Semantic
from egonav.sim.textures import KINDS, draw_recipe, render_texture, texture_size

ROBOT_HEIGHT_M = 0.95


def _geometry_digest(scenes) -> str:
    """SHA-256 over every box's centre, half extents, yaw and class, and the floor and room rectangles."""
    h = hashlib.sha256()
    for family, seed in scenes:
        scene = generate_scene(family, seed)
        for b in scene.boxes:
            h.update(np.array(b.centre + b.half + (b.yaw, int(b.semantic))).tobytes())
        h.update(scene.floor_rects.tobytes())
        h.update(scene.rooms.tobytes())
    return h.hexdigest()


def test_published_scenes_keep_their_geometry():
    # digest of the evaluation and tuning scenes as published before the look was built (commit 7d7fb7f):
    # walls, doors, furniture, floors and tour rooms are unchanged by materials and decor
    assert _geometry_digest(EVAL_SCENES + TUNING_SCENES)[:16] == EXPECTED_GEOMETRY


EXPECTED_GEOMETRY = "463bce64226caef2"


@pytest.mark.parametrize("family", list(FAMILIES))
def test_decor_stays_out_of_the_free_space(family):
    for seed in range(6):
        scene = generate_scene(family, seed)
        obstacles = scene.footprints(0.02, ROBOT_HEIGHT_M)
        for box in scene.decor:
            z0, z1 = box.z_range
            if z1 <= 0.012 or z0 >= ROBOT_HEIGHT_M:  # flat on the floor, or above the robot
                continue
            c, s = np.cos(box.yaw), np.sin(box.yaw)
            corners = np.array([[box.centre[0] + c * dx * box.half[0] - s * dy * box.half[1],
                                 box.centre[1] + s * dx * box.half[0] + c * dy * box.half[1]]
                                for dx in (-1, 1) for dy in (-1, 1)])
            assert disk_hits_boxes(corners, 0.031, *obstacles).all(), (family, seed, box)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_room_has_a_lamp_and_windows_are_on_the_outline(family):
    scene = generate_scene(family, 1)
    for x0, y0, x1, y1 in scene.floor_rects:
        inside = (scene.lamps[:, 0] > x0) & (scene.lamps[:, 0] < x1) & (scene.lamps[:, 1] > y0) & (scene.lamps[:, 1] < y1)
        assert inside.any()
    bx0, by0, bx1, by1 = scene.bounds
    for box in scene.decor:
        if scene.materials[box.material]["kind"] == "window":
            x, y = box.centre[:2]
            assert min(abs(x - bx0), abs(x - bx1), abs(y - by0), abs(y - by1)) < 0.1


def test_decor_does_not_cover_door_openings():
    scene = generate_scene("apartment", 2)
    doors = [b for b in scene.boxes if b.semantic == Semantic.DOOR and b.z_range[0] > 2.0]  # lintels
    for box in scene.decor:
        if box.semantic != Semantic.WALL:
            continue
        for lintel in doors:
            along = 0 if lintel.half[0] > lintel.half[1] else 1
            same_wall = abs(box.centre[1 - along] - lintel.centre[1 - along]) < 0.2
            overlap = abs(box.centre[along] - lintel.centre[along]) < box.half[along] + lintel.half[along]
            assert not (same_wall and overlap)


def test_the_look_does_not_depend_on_the_geometry_generator():
    a = generate_scene("bedroom", 5)
    assert a.decor == generate_scene("bedroom", 5).decor
    assert a.decor != generate_scene("bedroom", 6).decor


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_renders_the_same_pixels_for_the_same_recipe(kind):
    recipe = draw_recipe(np.random.default_rng(4), (kind,), image="coffee")
    a, b = render_texture(recipe), render_texture(recipe)
    assert a.dtype == np.uint8 and a.shape == (*texture_size(recipe), 3)
    assert np.array_equal(a, b)
    assert a.std() > 0.5 or kind == "lamp"  # not a flat colour


@pytest.mark.parametrize("kind", ["floor-carpet", "wall-paint", "ceiling", "fabric"])
def test_noise_textures_tile_without_a_seam(kind):
    img = render_texture(draw_recipe(np.random.default_rng(1), (kind,))).astype(float)
    inner = np.abs(np.diff(img, axis=1)).mean()
    seam = np.abs(img[:, 0] - img[:, -1]).mean()
    assert seam < 1.5 * inner + 0.5


@pytest.mark.parametrize("kind", ["wall-paint", "wall-stripes", "wall-pattern", "wall-panelled", "floor-wood",
                                  "floor-laminate", "floor-tile", "floor-carpet"])
def test_walls_and_floors_are_muted(kind):
    for seed in range(10):
        img = render_texture(draw_recipe(np.random.default_rng(seed), (kind,))).astype(float)
        saturation = (img.max(axis=2) - img.min(axis=2)) / np.maximum(img.max(axis=2), 1.0)
        assert np.median(saturation) < (0.3 if kind.startswith("wall") else 0.6)


def test_wall_texture_has_a_skirting_band_at_the_floor():
    img = render_texture(draw_recipe(np.random.default_rng(0), ("wall-paint",))).astype(float)
    skirting, above = img[:8].mean(axis=(0, 1)), img[20:40].mean(axis=(0, 1))
    assert np.abs(skirting - above).max() > 10  # row 0 is the bottom of the wall


def test_draw_recipe_advances_the_generator_the_same_for_any_kinds():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    draw_recipe(a, ("floor-wood", "floor-tile"))
    draw_recipe(b, ("fabric", "wood", "metal", "pot"))
    assert a.random() == b.random()


def _flat_frame(depth_m: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    return np.full((60, 80, 3), 120, dtype=np.uint8), np.full((60, 80), depth_m, dtype=np.float32)


def test_camera_effects_are_reproducible_per_episode_seed():
    rgb, depth = _flat_frame()
    a = CameraEffects().start(7).apply(rgb, depth, 0.0, 40.0)
    b = CameraEffects().start(7).apply(rgb, depth, 0.0, 40.0)
    c = CameraEffects().start(8).apply(rgb, depth, 0.0, 40.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[1], c[1])


def test_depth_noise_grows_with_the_square_of_range():
    rgb, depth = _flat_frame(3.0)
    _, noisy = CameraEffects().start(0).apply(rgb, depth, 0.0, 40.0)
    assert np.std(noisy - depth) == pytest.approx(1.425e-3 * 9.0, rel=0.1)


def test_edge_holes_appear_only_at_depth_jumps():
    rgb, depth = _flat_frame(3.0)
    depth[:, 40:] = 1.0
    _, noisy = CameraEffects(edge_hole_rate=1.0, depth_noise_per_m2=0.0).start(0).apply(rgb, depth, 0.0, 40.0)
    holes = np.argwhere(np.isnan(noisy))
    assert len(holes) == 2 * 60 and set(holes[:, 1]) == {39, 40}


def test_motion_blur_only_when_turning():
    rgb = np.zeros((20, 40, 3), dtype=np.uint8)
    rgb[:, 20:] = 200
    still = CameraEffects(exposure_stops=0.0, rgb_noise=0.0).start(0)
    sharp, _ = still.apply(rgb, np.ones((20, 40), np.float32), 0.0, 160.0)
    blurred, _ = still.apply(rgb, np.ones((20, 40), np.float32), 1.5, 160.0)  # 4 px at 1.5 rad/s
    assert np.array_equal(sharp, rgb)
    assert 0 < blurred[0, 19, 0] < 200 and 0 < blurred[0, 20, 0] < 200


def test_camera_effects_refuse_negative_parameters():
    with pytest.raises(ValueError, match="rgb_noise"):
        CameraEffects(rgb_noise=-1.0)
    with pytest.raises(ValueError, match="edge_hole_rate"):
        CameraEffects(edge_hole_rate=2.0)


def test_the_lamps_nearest_the_camera_are_lit_and_decor_never_collides():
    from egonav.sim.render import MujocoRenderer
    from egonav.sim.robot import RobotConfig

    scene = generate_scene("office", 0)
    assert len(scene.lamps) > 7
    renderer = MujocoRenderer(scene, RobotConfig(width_px=32, height_px=24))
    try:
        pose = np.array([3.0, 3.0, 0.0])
        renderer.render(pose)
        nearest = np.argsort(np.hypot(*(scene.lamps[:, :2] - pose[:2]).T), kind="stable")[:7]
        assert set(np.flatnonzero(renderer.model.light_active[1:])) == set(nearest)
        colliders = (renderer.model.geom_group == 4).sum()
        assert colliders == sum(b.semantic not in (Semantic.FLOOR, Semantic.CEILING) for b in scene.boxes)
    finally:
        renderer.close()
