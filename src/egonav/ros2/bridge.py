"""The ROS 2 node's logic without ROS: synchronised sensor messages in, agent commands, status and debug image out.

Messages are read by field name (:mod:`egonav.rosmsg`): ``sensor_msgs/Image`` or ``CompressedImage`` colour
and depth (registered to colour), ``sensor_msgs/CameraInfo``, ``nav_msgs/Odometry``. Colour is the reference
stream: each colour frame takes the depth (and odometry) message nearest in time within ``slop_s``
(:class:`~egonav.sync.NearestSync`). The agent is built when the camera is known (the first camera info, or
the map's recorded camera) and a goal is set (a node, or an image found by place recognition over the map).
The agent's sensor guard applies to every observation (stale, frozen, invalid depth: it holds still), and
:meth:`NavigationBridge.watchdog` commands a stop when no synchronised frame arrived within
``sensor_timeout_s``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egonav.agent import EgoNavAgent
from egonav.config import HEADLINE_PRESET, resolve_config
from egonav.geometry import CameraMount, PinholeCamera
from egonav.localization.goal import AmbiguousGoalError, GoalMatch
from egonav.observation import Command, Observation, Odometry
from egonav.rosmsg import (
    camera_info_to_camera,
    message_depth,
    message_rgb,
    odometry_to_pose,
    stamp_seconds,
)
from egonav.sync import NearestSync
from egonav.topomap import TopoMap, load_topomap
from egonav.topomap.io import read_rgb
from egonav.trace import StepTrace

__all__ = ["BridgeConfig", "BridgeOutput", "NavigationBridge", "bridge_config_from_parameters", "debug_image"]


@dataclass(frozen=True)
class BridgeConfig:
    """The node's parameters (ROS parameters of the same names; ``config_file`` is an egonav YAML).

    Attributes:
        map_dir: the map folder; preset / config_file: the agent's configuration (file on top of the preset).
        goal_node: the goal at start (−1: none yet); goal_image: or an image file of it ('' none).
        camera_height_m, camera_pitch_down_deg, camera_forward_m: the camera's mount on the robot (m, deg, m).
        slop_s: depth and odometry partner a colour frame within this time (s).
        sensor_timeout_s: stop when no synchronised frame arrived for this long (s).
        use_odometry: synchronise and pass wheel odometry to the agent.
        control_period_s: the agent's control period (s): the camera rate the robot runs at.
    """

    map_dir: str
    preset: str = HEADLINE_PRESET
    config_file: str = ""
    goal_node: int = -1
    goal_image: str = ""
    camera_height_m: float = CameraMount().height_m
    camera_pitch_down_deg: float = 0.0
    camera_forward_m: float = 0.0
    slop_s: float = 0.05
    sensor_timeout_s: float = 0.5
    use_odometry: bool = True
    control_period_s: float = 0.2


@dataclass(frozen=True, eq=False)
class BridgeOutput:
    """What one synchronised frame (or a watchdog tick) gives: the command to publish, the status (JSON-able)
    and the debug image (H×W×3 uint8, None when no frame was processed)."""

    command: Command
    status: dict
    debug_rgb: np.ndarray | None = None


PHASE_COLOURS = {"tracking": (60, 170, 70), "holding": (230, 160, 20), "backtracking": (200, 60, 200),
                 "relocalizing": (200, 60, 200), "failed": (200, 40, 40), "waiting": (120, 120, 120),
                 "done": (40, 90, 220)}


def _disc(image: np.ndarray, uv: np.ndarray | None, colour: tuple[int, int, int], radius: int = 5) -> None:
    if uv is None or not np.isfinite(uv).all():
        return
    h, w = image.shape[:2]
    v, u = np.ogrid[:h, :w]
    image[(u - uv[0]) ** 2 + (v - uv[1]) ** 2 <= radius * radius] = colour


def debug_image(rgb: np.ndarray, trace: StepTrace | None, camera: PinholeCamera, mount: CameraMount,
                phase: str) -> np.ndarray:
    """The camera image with the prediction ŵ (blue) and the refined waypoint w* (orange) drawn where they
    lie on the floor, and a bar along the top in the colour of the phase."""
    from egonav.viz.debug_panel import project_floor_point

    image = rgb.copy()
    if trace is not None and trace.prediction is not None:
        _disc(image, project_floor_point(trace.prediction.waypoint[:2], camera, mount), (40, 90, 220))
    if trace is not None and trace.refinement is not None:
        _disc(image, project_floor_point(trace.refinement.w_star[:2], camera, mount), (250, 150, 20), 6)
    image[: max(3, image.shape[0] // 40)] = PHASE_COLOURS.get(phase, (120, 120, 120))
    return image


class NavigationBridge:
    """Messages → agent → outputs. Call the ``on_*`` methods from subscriptions, :meth:`watchdog` from a timer;
    ``now_s`` is the node's clock in seconds (the messages' time base)."""

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.topomap: TopoMap = load_topomap(config.map_dir)
        self.agent_config = resolve_config(config.preset or None, Path(config.config_file) if config.config_file
                                           else None, default_preset=HEADLINE_PRESET).config
        self.mount = CameraMount(config.camera_height_m, config.camera_pitch_down_deg, config.camera_forward_m)
        streams = ["depth"] + (["odometry"] if config.use_odometry else [])
        self.sync = NearestSync(streams, config.slop_s)
        self.camera: PinholeCamera | None = self.topomap.camera
        self.agent: EgoNavAgent | None = None
        self.goal: int | None = None
        self.goal_match: GoalMatch | None = None
        self.finished: str | None = None  # the stop reason once an episode ended
        self.last_frame_s: float | None = None
        self.last_trace: StepTrace | None = None
        self.problem: str | None = None  # the last thing that went wrong, for the status
        self._pending_goal = (config.goal_node if config.goal_node >= 0 else None, config.goal_image or None)

    # --------------------------------------------------------------------------------- inputs
    def on_camera_info(self, msg) -> None:
        camera = camera_info_to_camera(msg)
        if self.agent is not None and camera != self.camera:
            self.problem = (f"camera info changed to {camera.width}×{camera.height} while navigating; "
                            "keeping the camera the agent was built with")
            return
        self.camera = camera

    def on_colour(self, msg, now_s: float) -> list[BridgeOutput]:
        return self._outputs(self.sync.add_reference(stamp_seconds(msg.header.stamp), msg), now_s)

    def on_depth(self, msg, now_s: float) -> list[BridgeOutput]:
        return self._outputs(self.sync.add("depth", stamp_seconds(msg.header.stamp), msg), now_s)

    def on_odometry(self, msg, now_s: float) -> list[BridgeOutput]:
        if not self.config.use_odometry:
            return []
        return self._outputs(self.sync.add("odometry", stamp_seconds(msg.header.stamp), msg), now_s)

    def set_goal_node(self, node: int) -> dict:
        """A new goal node: the agent restarts toward it (localizing itself against the whole map)."""
        self._pending_goal = (int(node), None)
        return self._start_if_ready()

    def set_goal_image(self, image: str | Path | np.ndarray) -> dict:
        """A new goal as an image (file or H×W×3 uint8): its node by place recognition over the map."""
        self._pending_goal = (None, image)
        return self._start_if_ready()

    def watchdog(self, now_s: float) -> BridgeOutput | None:
        """A stop when no synchronised frame has arrived within ``sensor_timeout_s`` (None otherwise)."""
        if self.last_frame_s is not None and now_s - self.last_frame_s <= self.config.sensor_timeout_s:
            return None
        age = "no frame yet" if self.last_frame_s is None else f"no synchronised frame for {now_s - self.last_frame_s:.2f} s"
        return BridgeOutput(Command.stop(), self.status(hold_reason=f"sensor timeout: {age}"))

    # --------------------------------------------------------------------------------- state
    def status(self, trace: StepTrace | None = None, hold_reason: str | None = None) -> dict:
        """The node's status: phase, matched node, subgoal, goal, reasons, the arrival check's action at the goal
        node (stop, home, search, lost), command, stage times."""
        trace = trace or self.last_trace
        phase = "waiting" if self.agent is None or self.goal is None else "done" if self.finished else (
            trace.phase.value if trace is not None else "starting")
        status = {
            "phase": phase, "goal_node": self.goal,
            "goal_confidence": None if self.goal_match is None else round(self.goal_match.confidence, 3),
            "matched_node": None if trace is None or trace.track is None else trace.track.matched_node,
            "subgoal_node": None if trace is None else trace.subgoal_node,
            "stop_reason": self.finished, "hold_reason": hold_reason or (trace.hold_reason if trace else None),
            "problem": self.problem, "dropped_frames": dict(self.sync.dropped),
            "arrival": None if trace is None or trace.arrival is None else trace.arrival.action,
        }
        if trace is not None:
            status.update(time_s=trace.time_s, v_mps=trace.command.v_mps, omega_radps=trace.command.omega_radps,
                          stage_ms={k: round(v, 2) for k, v in trace.stage_ms.items()})
        return status

    def _start_if_ready(self) -> dict:
        node, image = self._pending_goal
        if self.camera is None or (node is None and image is None):
            return self.status()
        if self.agent is None:
            self.agent = EgoNavAgent(self.agent_config, self.camera, self.mount,
                                     control_period_s=self.config.control_period_s)
            self.topomap = self.agent.prepare_map(self.topomap)
        self._pending_goal = (None, None)
        try:
            if image is not None:
                self.goal_match = self.agent.find_goal(self.topomap, read_rgb(image) if not isinstance(image, np.ndarray)
                                                       else image)
                node = self.goal_match.node
            else:
                self.goal_match = None
            self.agent.reset(self.topomap, node)
        except (AmbiguousGoalError, ValueError, KeyError) as err:
            self.problem, self.goal = f"goal refused: {err}", None
            return self.status()
        self.goal, self.finished, self.last_trace, self.problem = node, None, None, None
        return self.status()

    def _outputs(self, matches, now_s: float) -> list[BridgeOutput]:
        return [self._step(match, now_s) for match in matches]

    def _step(self, match, now_s: float) -> BridgeOutput:
        self.last_frame_s = now_s
        colour, depth = message_rgb(match.message), message_depth(match.partners["depth"])
        if self.agent is None or self.goal is None:
            self._start_if_ready()
        camera = self.camera or PinholeCamera.from_fov(colour.shape[1], colour.shape[0], 90.0)
        if self.agent is None or self.goal is None or self.finished:
            status = self.status()
            return BridgeOutput(Command.stop(), status, debug_image(colour, None, camera, self.mount, status["phase"]))
        odometry = None
        if "odometry" in match.partners:
            stamp, pose = odometry_to_pose(match.partners["odometry"])
            odometry = Odometry(pose, stamp)
        try:
            obs = Observation(colour, depth, camera, self.mount, match.stamp_s, odometry=odometry)
        except ValueError as err:  # images of another size than the camera info says
            self.problem = f"observation refused: {err}"
            status = self.status(hold_reason=self.problem)
            return BridgeOutput(Command.stop(), status, None)
        command, trace = self.agent.step(obs, now_s=now_s)
        self.last_trace = trace
        if trace.done:
            self.finished = trace.stop_reason
            command = Command.stop()
        status = self.status(trace)
        return BridgeOutput(command, status, debug_image(colour, trace, camera, self.mount, status["phase"]))


def bridge_config_from_parameters(values: dict) -> BridgeConfig:
    """A BridgeConfig from ROS parameter values (unknown names refused, types checked by the dataclass's)."""
    fields = {f.name: f for f in dataclasses.fields(BridgeConfig)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"unknown egonav node parameter(s) {unknown}; known: {sorted(fields)}")
    if not values.get("map_dir"):
        raise ValueError("parameter map_dir is required (the map folder)")
    converted = {}
    for name, value in values.items():
        kind = type(getattr(BridgeConfig, name, "")) if name != "map_dir" else str
        try:
            converted[name] = kind(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name}: {value!r} is not a {kind.__name__}") from None
        if isinstance(converted[name], float) and not math.isfinite(converted[name]):
            raise ValueError(f"parameter {name} must be finite, got {value!r}")
    return BridgeConfig(**converted)
