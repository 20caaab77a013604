"""The ROS 2 node's bridge, driven by ROS messages of rosbags' types through CDR: the same commands as the
agent fed the same observations, waiting for a goal, the sensor timeout, parameters."""

import json

import pytest

pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from egonav.geometry import Pose2D  # noqa: E402
from egonav.observation import Command  # noqa: E402
from egonav.ros2.bridge import BridgeConfig, NavigationBridge, bridge_config_from_parameters  # noqa: E402
from egonav.rosmsg import (  # noqa: E402
    camera_info_message,
    command_to_twist,
    depth_to_image,
    odometry_message,
    rgb_to_image,
    twist_to_command,
)
from egonav.topomap import save_topomap  # noqa: E402
from tests.conftest import small_sim_episode  # noqa: E402

ROS2 = get_typestore(Stores.ROS2_HUMBLE)


def types(name):
    return ROS2.types[name]


def over_the_wire(msg):
    """A message serialised to CDR and read back, as a subscriber receives it."""
    return ROS2.deserialize_cdr(ROS2.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def messages(obs):
    """(colour, depth, odometry) messages of an observation, stamped with its time."""
    t = obs.time_s
    odometry = None if obs.odometry is None else over_the_wire(odometry_message(types, obs.odometry.pose, obs.odometry.time_s))
    return (over_the_wire(rgb_to_image(types, obs.rgb, t, "camera")),
            over_the_wire(depth_to_image(types, obs.depth, t, "camera", "32FC1")), odometry)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """The short episode 0 with the robot's wheel odometry in every observation, and its map saved."""
    from egonav.sim.env import NavigationEnv
    from egonav.sim.odometry import OdometryNoise

    folder = tmp_path_factory.mktemp("bridge")
    agent, env, world, episode = small_sim_episode(folder, seed=0)
    env = NavigationEnv(world.scene, episode, env.robot, renderer=world.renderer, free=world.free,
                        odometry=OdometryNoise())
    save_topomap(world.topomap, folder / "map")
    return agent, env, world, episode, folder / "map"


def bridge_for(map_dir, mount, preset="egonav", **overrides):
    return NavigationBridge(BridgeConfig(str(map_dir), preset=preset, camera_height_m=mount.height_m,
                                         camera_pitch_down_deg=mount.pitch_down_deg,
                                         camera_forward_m=mount.forward_m, **overrides))


def test_the_bridge_commands_what_the_agent_commands_on_the_same_frames(episode):
    """egonav+ (odometry and vpr-sim) fed the simulator's frames directly, and the bridge fed the same frames
    as ROS messages: the same commands, step by step."""
    from egonav.agent import EgoNavAgent
    from egonav.config import preset

    direct_agent, env, world, ep, map_dir = episode
    agent = EgoNavAgent(preset("egonav+"), direct_agent.camera, direct_agent.mount)
    bridge = bridge_for(map_dir, agent.mount, preset="egonav+")
    bridge.on_camera_info(over_the_wire(camera_info_message(types, agent.camera, 0.0, "camera")))
    assert bridge.set_goal_node(ep.goal_node)["goal_node"] == ep.goal_node
    agent.reset(agent.prepare_map(world.topomap), ep.goal_node)
    obs = env.reset()
    for _ in range(15):
        expected, trace = agent.step(obs, now_s=obs.time_s)
        colour, depth, odometry = messages(obs)
        assert bridge.on_depth(depth, obs.time_s) == [] and bridge.on_odometry(odometry, obs.time_s) == []
        (output,) = bridge.on_colour(colour, obs.time_s)  # its depth and odometry are there: matched at once
        assert output.command.v_mps == pytest.approx(expected.v_mps, abs=1e-9)
        assert output.command.omega_radps == pytest.approx(expected.omega_radps, abs=1e-9)
        assert output.status["phase"] == trace.phase.value
        assert output.debug_rgb.shape == obs.rgb.shape
        json.dumps(output.status)  # what ~/status publishes
        obs, _ = env.step(expected)


def test_until_a_goal_is_given_the_robot_is_told_to_stand_still(episode):
    agent, env, world, ep, map_dir = episode
    bridge = bridge_for(map_dir, agent.mount)
    bridge.on_camera_info(over_the_wire(camera_info_message(types, agent.camera, 0.0, "camera")))
    colour, depth, odometry = messages(env.reset())
    bridge.on_depth(depth, 0.0)
    bridge.on_odometry(odometry, 0.0)
    (output,) = bridge.on_colour(colour, 0.0)
    assert output.command == Command.stop() and output.status["phase"] == "waiting"


def test_a_goal_the_map_does_not_have_is_refused_in_the_status(episode):
    agent, env, world, ep, map_dir = episode
    bridge = bridge_for(map_dir, agent.mount)
    bridge.on_camera_info(over_the_wire(camera_info_message(types, agent.camera, 0.0, "camera")))
    status = bridge.set_goal_node(world.topomap.num_nodes + 5)
    assert status["goal_node"] is None and "goal refused" in status["problem"]


def test_a_stale_frame_makes_the_agent_hold(episode):
    agent, env, world, ep, map_dir = episode
    bridge = bridge_for(map_dir, agent.mount, use_odometry=False)
    bridge.on_camera_info(over_the_wire(camera_info_message(types, agent.camera, 0.0, "camera")))
    bridge.set_goal_node(ep.goal_node)
    colour, depth, _ = messages(env.reset())
    bridge.on_depth(depth, 5.0)
    (output,) = bridge.on_colour(colour, 5.0)  # received 5 s after it was taken
    assert output.command == Command.stop() and output.status["phase"] == "holding"
    assert "old" in output.status["hold_reason"] or "stale" in output.status["hold_reason"]


def test_the_watchdog_stops_the_robot_when_frames_stop(episode):
    agent, env, world, ep, map_dir = episode
    bridge = bridge_for(map_dir, agent.mount, use_odometry=False, sensor_timeout_s=0.5)
    assert bridge.watchdog(0.0).command == Command.stop()  # nothing yet
    colour, depth, _ = messages(env.reset())
    bridge.on_depth(depth, 0.0)
    bridge.on_colour(colour, 0.0)
    assert bridge.watchdog(0.4) is None
    late = bridge.watchdog(0.7)
    assert late.command == Command.stop() and "sensor timeout" in late.status["hold_reason"]


def test_commands_become_twists_on_the_wire():
    twist = over_the_wire(command_to_twist(types, Command(0.25, -0.5)))
    assert twist_to_command(twist) == Command(0.25, -0.5)


def test_parameters_are_checked_by_name_and_type(tmp_path):
    config = bridge_config_from_parameters({"map_dir": str(tmp_path), "goal_node": 3, "slop_s": 0.1})
    assert (config.goal_node, config.slop_s) == (3, 0.1)
    with pytest.raises(ValueError, match="unknown egonav node parameter"):
        bridge_config_from_parameters({"map_dir": str(tmp_path), "map": "x"})
    with pytest.raises(ValueError, match="map_dir is required"):
        bridge_config_from_parameters({"goal_node": 1})
    with pytest.raises(ValueError, match="slop_s"):
        bridge_config_from_parameters({"map_dir": str(tmp_path), "slop_s": "fast"})


def test_the_odometry_message_carries_the_pose_the_agent_gets():
    msg = over_the_wire(odometry_message(types, Pose2D(1.0, 2.0, 0.5), 3.0))
    assert msg.pose.pose.position.x == 1.0 and msg.header.stamp.sec == 3
