import math

import numpy as np
import pytest

from egonav.observation import Command
from egonav.sim.crowd import Walker
from egonav.sim.env import NavigationEnv
from egonav.sim.episodes import Episode
from egonav.sim.robot import RobotConfig, integrate_unicycle
from egonav.sim.scene import Box, Scene, Semantic

MAT = {"m": {"kind": "laminate", "colors": [[120, 120, 120], [130, 130, 130]], "seed": 0}}


def test_unicycle_straight_and_quarter_circle():
    np.testing.assert_allclose(integrate_unicycle(np.zeros(3), 0.5, 0.0, [2.0])[0], [1.0, 0.0, 0.0], atol=1e-12)
    # v = ω·r with r = 1: a quarter turn ends at (1, 1) facing +y
    end = integrate_unicycle(np.zeros(3), math.pi / 2, math.pi / 2, [1.0])[0]
    np.testing.assert_allclose(end, [1.0, 1.0, math.pi / 2], atol=1e-12)
    turn = integrate_unicycle(np.array([1.0, 2.0, 0.0]), 0.0, 1.0, [1.0])[0]
    np.testing.assert_allclose(turn, [1.0, 2.0, 1.0], atol=1e-12)


def _room_with_wall_ahead():
    boxes = (Box((0, 0, -0.01), (5, 5, 0.01), 0.0, Semantic.FLOOR, "m"),
             Box((1.5, 0, 1.3), (0.05, 5, 1.3), 0.0, Semantic.WALL, "m"))
    return Scene("test", 0, boxes, np.array([[-5, -5, 5, 5]]), np.array([[-5, -5, 5, 5]]), MAT)


def _episode(people=()):
    return Episode("short", 0, "test", 0, 0, 1, (0.0, 0.0, 0.0), (-3.0, 0.0), 3.0, 3.0, people)


ROBOT = RobotConfig(width_px=32, height_px=24)


def test_driving_into_a_wall_stops_at_contact_and_records_it():
    env = NavigationEnv(_room_with_wall_ahead(), _episode(), ROBOT)
    obs = env.reset()
    assert obs.rgb.shape == (24, 32, 3) and obs.labels is not None
    for _ in range(20):
        _, info = env.step(Command(0.5, 0.0))
    assert info["collisions"] >= 1 and env.collisions[0].kind == "static"
    # wall face at x = 1.45, robot radius 0.18: it never penetrates, and is within one sub-step of contact
    assert 1.45 - 0.18 - 0.5 / 50 - 1e-9 <= env.pose[0] <= 1.45 - 0.18 + 1e-9
    assert env.collisions[0].xy[0] == pytest.approx(1.27, abs=0.011)


def test_speed_limits_and_time():
    env = NavigationEnv(_room_with_wall_ahead(), _episode(), ROBOT)
    _, info = env.step(Command(-5.0, 9.0))  # clipped to reverse 0.3 m/s and 1.5 rad/s for 0.2 s
    assert info["time_s"] == pytest.approx(0.2)
    assert info["pose"][2] == pytest.approx(0.3)
    assert info["path_length_m"] == pytest.approx(0.06, abs=1e-4)  # chords of the 10 sub-steps
    assert not info["collided"]


def test_bad_commands_and_starts_are_rejected():
    with pytest.raises(ValueError, match="finite"):
        Command(float("nan"), 0.0)
    env = NavigationEnv(_room_with_wall_ahead(), _episode(), ROBOT)
    with pytest.raises(TypeError, match="Command"):
        env.step((0.1, 0.0))
    inside = Episode("short", 0, "test", 0, 0, 1, (1.5, 0.0, 0.0), (-3.0, 0.0), 3.0, 3.0)
    with pytest.raises(ValueError, match="inside an obstacle"):
        NavigationEnv(_room_with_wall_ahead(), inside, ROBOT)


def _walker_down_the_y_axis(attentive):
    return Walker((0.0, 2.0), (0.0, 2.0), (0.0, -2.0), 1.0, attentive=attentive)  # through the robot at (0, 0)


def test_an_inattentive_walker_walks_into_the_stopped_robot():
    env = NavigationEnv(_room_with_wall_ahead(), _episode((_walker_down_the_y_axis(False),)), ROBOT)
    env.reset()
    infos = [env.step(Command(0.0, 0.0))[1] for _ in range(15)]
    assert any(i["collided"] for i in infos) and env.collisions[0].kind == "by-person"


def test_an_attentive_walker_gives_way_to_the_stopped_robot():
    env = NavigationEnv(_room_with_wall_ahead(), _episode((_walker_down_the_y_axis(True),)), ROBOT)
    env.reset()
    infos = [env.step(Command(0.0, 0.0))[1] for _ in range(40)]
    assert not any(i["collided"] for i in infos)
    assert env.crowd.positions[0, 1] < -0.5  # it walked around the robot, not into it


def test_driving_into_a_person_is_the_robots_collision_and_the_person_is_rendered():
    standing = Walker((1.0, 0.0), (1.0, 0.0), (1.0, 0.0), 1.0, attentive=False)
    env = NavigationEnv(_room_with_wall_ahead(), _episode((standing,)), ROBOT)
    seen = env.reset()
    assert not np.array_equal(seen.rgb, NavigationEnv(_room_with_wall_ahead(), _episode(), ROBOT).reset().rgb)
    infos = [env.step(Command(0.5, 0.0))[1] for _ in range(10)]
    assert any(i["collided"] for i in infos) and env.collisions[0].kind == "person"


def test_camera_effects_change_the_frames_and_repeat_per_episode():
    from egonav.sim.camera_effects import CameraEffects

    scene = _room_with_wall_ahead()
    clean = NavigationEnv(scene, _episode(), ROBOT).reset()
    env = NavigationEnv(scene, _episode(), ROBOT, effects=CameraEffects())
    first = env.reset()
    assert not np.array_equal(first.rgb, clean.rgb)
    wall = np.isfinite(clean.depth)
    assert 0 < np.nanmax(np.abs(first.depth - clean.depth)[wall]) < 0.2
    again = env.reset()  # the effects restart with the episode's seed
    assert np.array_equal(again.rgb, first.rgb)
