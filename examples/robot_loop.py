"""Your own robot loop with egonav's Python API: a map, a goal image, observations in, commands out.

Usage: MUJOCO_GL=egl python examples/robot_loop.py [--map MAPDIR] [--goal-image IMG]

`drive_to` is all a robot needs; `SimulatedRobot` stands in for yours (replace its three methods with your
camera, odometry and base drivers). Without --map the example records a map of a simulated bedroom first
and takes the goal photograph from it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from egonav.agent import EgoNavAgent
from egonav.config import preset
from egonav.geometry import CameraMount, PinholeCamera
from egonav.observation import Command, Observation
from egonav.topomap import load_topomap
from egonav.topomap.io import read_rgb


def drive_to(robot, map_dir: Path, goal_image: np.ndarray, camera: PinholeCamera, mount: CameraMount,
             preset_name: str = "egonav+", max_steps: int = 2000) -> str:
    """Navigate ``robot`` to the place ``goal_image`` shows on the map in ``map_dir``; returns the stop reason."""
    agent = EgoNavAgent(preset(preset_name), camera, mount, control_period_s=robot.period_s)
    topomap = agent.prepare_map(load_topomap(map_dir))  # descriptors of the agent's place recognition
    goal = agent.find_goal(topomap, goal_image)  # raises AmbiguousGoalError naming the candidates
    print(f"goal: node {goal.node} (confidence {goal.confidence:.2f})")
    agent.reset(topomap, goal.node)  # the first observation localizes the robot against the whole map
    for _ in range(max_steps):
        rgb, depth, stamp_s, odometry = robot.read_sensors()  # H×W×3 uint8, H×W float32 m (NaN invalid), s
        obs = Observation(rgb, depth, camera, mount, stamp_s, odometry=odometry)
        command, trace = agent.step(obs, now_s=robot.clock_s())  # holds still on stale or invalid data
        robot.send(command)
        if trace.done:
            robot.send(Command.stop())
            return trace.stop_reason
    robot.send(Command.stop())
    return "step limit"


class SimulatedRobot:
    """The embedded simulator behind the three calls a real robot answers."""

    def __init__(self, family: str, seed: int, start_node: int, goal_node: int, map_dir: Path) -> None:
        from egonav.sim.env import NavigationEnv
        from egonav.sim.episodes import custom_episode
        from egonav.sim.freespace import FreeSpace
        from egonav.sim.layouts import generate_scene
        from egonav.sim.odometry import OdometryNoise
        from egonav.sim.robot import RobotConfig

        self.config = RobotConfig()
        scene = generate_scene(family, seed)
        free = FreeSpace.from_scene(scene, self.config.radius_m, self.config.height_m)
        episode = custom_episode(load_topomap(map_dir), free, family, seed, start_node, goal_node)
        self.env = NavigationEnv(scene, episode, self.config, free=free, odometry=OdometryNoise())
        self.period_s = 1.0 / self.config.control_rate_hz
        self.obs = self.env.reset()
        self.goal_xy = np.array(episode.goal_xy)

    def read_sensors(self):
        return self.obs.rgb, self.obs.depth, self.obs.time_s, self.obs.odometry

    def clock_s(self) -> float:
        return self.obs.time_s

    def send(self, command: Command) -> None:
        self.obs, _ = self.env.step(command)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", type=Path, default=None, help="a map of the bedroom scene (default: record one)")
    parser.add_argument("--goal-image", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("demo-output/robot-loop"))
    parser.add_argument("--preset", default="egonav+")
    args = parser.parse_args()
    family, seed = "bedroom", 2
    map_dir = args.map
    if map_dir is None:
        from egonav.sim.collect import collect_map
        from egonav.sim.layouts import generate_scene
        from egonav.topomap import save_topomap

        map_dir = save_topomap(collect_map(generate_scene(family, seed)), args.out / "map")
    topomap = load_topomap(map_dir)
    goal_node = int(topomap.shortest_path(0, topomap.num_nodes // 2)[-1])
    goal_image = read_rgb(args.goal_image) if args.goal_image else topomap.views[topomap.views_of(goal_node)[0]].rgb
    robot = SimulatedRobot(family, seed, start_node=0, goal_node=goal_node, map_dir=map_dir)
    reason = drive_to(robot, map_dir, goal_image, robot.config.camera(), robot.config.mount(), args.preset)
    distance = float(np.linalg.norm(robot.env.pose[:2] - robot.goal_xy))
    print(f"stopped: {reason}, {distance:.2f} m from the goal, after {robot.obs.time_s:.1f} s")


if __name__ == "__main__":
    main()
