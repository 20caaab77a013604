"""A Gymnasium-style navigation environment: ``reset() → observation``, ``step(command) → observation, info``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.observation import Command, Observation, Odometry
from egonav.sim.camera_effects import CameraEffects
from egonav.sim.crowd import Crowd
from egonav.sim.episodes import Episode
from egonav.sim.freespace import FreeSpace, disk_hits_boxes
from egonav.sim.odometry import OdometryNoise, OdometrySimulator
from egonav.sim.render import PERSON_RADIUS_M, Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig, integrate_unicycle
from egonav.sim.scene import Scene

__all__ = ["Collision", "NavigationEnv"]


@dataclass(frozen=True)
class Collision:
    """Where (world x, y in m) and when (s) the robot touched something, and what: 'static' (a wall or
    furniture), 'person' (the robot drove into a person: it was moving toward them at 0.02 m/s or more) or
    'by-person' (a person walked into the robot while it stood still or moved away from them)."""

    time_s: float
    xy: tuple[float, float]
    kind: str


class NavigationEnv:
    """The robot in a scene for one episode.

    ``step`` applies a velocity command for one control period (1 / control_rate_hz), checking the
    disk footprint for collisions at every sub-step; on contact the robot stays at its last free
    sub-step pose and the collision is recorded. The episode's walkers (:mod:`egonav.sim.crowd`) move at
    every sub-step, seeing the robot where it is.
    ``effects`` adds a real camera's exposure drift, noise, blur and depth errors to every frame;
    ``odometry`` gives every observation wheel odometry of the executed motion with those errors (None:
    the observations carry no odometry). ``labels``: the observations carry the simulator's per-pixel
    labels (a second render pass; only ground-truth segmenters read them).
    """

    def __init__(self, scene: Scene, episode: Episode, robot: RobotConfig | None = None, *,
                 lighting: Lighting | None = None, renderer: MujocoRenderer | None = None,
                 free: FreeSpace | None = None, effects: CameraEffects | None = None,
                 odometry: OdometryNoise | None = None, labels: bool = True) -> None:
        self.scene, self.episode, self.labels = scene, episode, labels
        self.effects, self.odometry = effects, odometry
        self.robot = robot or RobotConfig()
        self.free = free or FreeSpace.from_scene(scene, self.robot.radius_m, self.robot.height_m)
        self.renderer = renderer or MujocoRenderer(scene, self.robot, lighting=lighting, num_people=len(episode.people))
        if lighting is not None:
            self.renderer.set_lighting(lighting)
        if self.renderer.num_people < len(episode.people):
            raise ValueError(f"the renderer shows {self.renderer.num_people} people, the episode has {len(episode.people)}")
        self._boxes = scene.footprints(0.02, self.robot.height_m)
        self._camera, self._mount = self.robot.camera(), self.robot.mount()
        self._goal_field = self.free.geodesic_from(np.asarray(episode.goal_xy))
        self.crowd = Crowd(episode.people, self.free)
        self.reset()

    def reset(self) -> Observation:
        """Put the robot at the episode's start pose at time 0."""
        start = np.asarray(self.episode.start_pose, dtype=float)
        self.crowd.reset()
        if self._hits(start[None, :2], self.crowd.positions[None]).any():
            raise ValueError(f"start pose {np.round(start, 3).tolist()} is inside an obstacle")
        self.pose = start
        self.time_s = 0.0
        self.path_length_m = 0.0
        self.collisions: list[Collision] = []
        self._yaw_rate = 0.0
        self._effects = self.effects.start(self.episode.seed) if self.effects is not None else None
        self._odometry = OdometrySimulator(self.odometry, self.episode.seed) if self.odometry is not None else None
        return self._observe()

    def _hits(self, xy: np.ndarray, people_xy: np.ndarray) -> np.ndarray:
        """(K,) whether the robot disc at each of K positions touches a wall, furniture or a person (people
        at (K, P, 2))."""
        static = disk_hits_boxes(xy, self.robot.radius_m, *self._boxes)
        if not self.episode.people:
            return static
        close = np.linalg.norm(people_xy - xy[:, None, :], axis=-1) < self.robot.radius_m + PERSON_RADIUS_M
        return static | close.any(axis=1)

    @staticmethod
    def _toward_nearest_person(pose: np.ndarray, v_mps: float, people_xy: np.ndarray) -> float:
        """The robot's speed (m/s) toward the nearest person: its velocity v along its heading, projected on
        the direction to them (negative when it moves away)."""
        offset = people_xy - pose[:2]
        nearest = offset[int(np.argmin(np.linalg.norm(offset, axis=1)))]
        heading = np.array([np.cos(pose[2]), np.sin(pose[2])])
        return float(v_mps * heading @ nearest / max(np.linalg.norm(nearest), 1e-9))

    def _observe(self) -> Observation:
        if self.episode.people:
            people = self.crowd.positions
            padded = np.full((self.renderer.num_people, 2), np.nan)
            padded[: len(people)] = people
            self.renderer.set_people(padded)
        view = self.renderer.render(self.pose, labels=self.labels)
        rgb, depth = view.rgb, view.depth
        if self._effects is not None:
            rgb, depth = self._effects.apply(rgb, depth, self._yaw_rate, self._camera.fx)
        odometry = Odometry(self._odometry.pose, self.time_s) if self._odometry is not None else None
        return Observation(rgb, depth, self._camera, self._mount, self.time_s, view.labels, odometry)

    def step(self, command: Command) -> tuple[Observation, dict]:
        """Apply ``command`` for one control period; returns the new observation and an info dict with
        ``pose`` (x, y, yaw), ``collided`` (this step), ``collisions`` (total), ``distance_to_goal_m``
        (geodesic), ``euclidean_to_goal_m``, ``path_length_m`` (driven so far) and ``time_s``."""
        if not isinstance(command, Command):
            raise TypeError(f"step expects a Command, got {type(command).__name__}")
        r = self.robot
        v = float(np.clip(command.v_mps, -r.max_reverse_mps, r.max_speed_mps))
        w = float(np.clip(command.omega_radps, -r.max_yaw_rate_radps, r.max_yaw_rate_radps))
        dt = 1.0 / r.control_rate_hz
        times = np.arange(1, r.substeps + 1) * dt / r.substeps
        poses = integrate_unicycle(self.pose, v, w, times)
        self._yaw_rate = w
        people = np.stack([self.crowd.step(dt / r.substeps, xy, r.radius_m).copy() for xy in poses[:, :2]]) \
            if self.episode.people else np.empty((len(poses), 0, 2))
        hit = self._hits(poses[:, :2], people)
        collided = bool(hit.any())
        if collided:
            first = int(np.argmax(hit))
            if disk_hits_boxes(poses[first:first + 1, :2], r.radius_m, *self._boxes)[0]:
                kind = "static"
            else:
                kind = "person" if self._toward_nearest_person(poses[first], v, people[first]) >= 0.02 else "by-person"
            self.collisions.append(Collision(self.time_s + float(times[first]), tuple(map(float, poses[first, :2])),
                                             kind))
            poses = poses[:first]
        if len(poses):
            track = np.vstack([self.pose[None, :2], poses[:, :2]])
            self.path_length_m += float(np.linalg.norm(np.diff(track, axis=0), axis=1).sum())
            if self._odometry is not None:
                self._odometry.advance(self.pose, poses[-1])
            self.pose = poses[-1]
        self.time_s += dt
        return self._observe(), self.info(collided)

    def info(self, collided: bool = False) -> dict:
        ij = self.free.grid.cell_of(self.pose[:2])
        geodesic = float(self._goal_field[ij[0], ij[1]]) if self.free.grid.contains(ij) else math.inf
        return {
            "pose": tuple(map(float, self.pose)),
            "collided": collided,
            "collisions": len(self.collisions),
            "distance_to_goal_m": geodesic,
            "euclidean_to_goal_m": float(np.hypot(*(self.pose[:2] - np.asarray(self.episode.goal_xy)))),
            "path_length_m": self.path_length_m,
            "time_s": self.time_s,
        }
