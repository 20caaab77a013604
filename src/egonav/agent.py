"""EgoNavAgent: localization → prediction → perception/refinement → modulation → planner, one cycle per step.

The agent is transport-agnostic: it consumes :class:`~egonav.observation.Observation` and returns a
:class:`~egonav.observation.Command` with a :class:`StepTrace` holding every intermediate result and
the wall time of each stage. It never knows the robot's true pose: only the map node it matches and,
with a tracker that estimates it (``odometry``), its pose relative to Γ from odometry and VPR.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable

import numpy as np

from egonav.config import AgentConfig, preset, require_implemented
from egonav.geometry import CameraMount, PinholeCamera, Pose2D
from egonav.localization import (
    TRACKERS,
    ClosedLoopRecovery,
    Motion,
    Recovery,
    RecoveryStep,
    SequenceLocalizer,
    Tracker,
    TrackStep,
    views_along,
)
from egonav.localization.arrival import ArrivalStep, GoalArrival
from egonav.localization.goal import GoalMatch, find_goal_node
from egonav.observation import Command, Observation, Odometry
from egonav.perception import make_segmenter
from egonav.perception.base import Segmenter
from egonav.perception.birdseye import birdseye_grid
from egonav.planner.avoidance import People, PeopleAwareness
from egonav.planner.direct import pd_command
from egonav.planner.falco import FalcoPlanner, obstacle_cloud
from egonav.planner.follower import PathFollower
from egonav.planner.memory import ObstacleMemory
from egonav.planner.modulation import default_params, modulate
from egonav.planner.trail import BackOff, Trail, reverse_clearance_m
from egonav.prediction import make_predictor
from egonav.prediction.base import SubgoalQuery, WaypointPredictor
from egonav.prediction.map_poses import heading_offset
from egonav.refinement import refine_waypoint
from egonav.safety import SensorFault, SensorGuard, clean_depth
from egonav.topomap import TopoMap
from egonav.trace import Phase, StepTrace
from egonav.vpr import make_descriptor
from egonav.vpr.base import DescriptorBackend
from egonav.vpr.matching import NodeDescriptors, describe_map

__all__ = ["EgoNavAgent"]


class EgoNavAgent:
    """One agent = one configuration (a preset or any AgentConfig) and its stages."""

    def __init__(self, config: AgentConfig, camera: PinholeCamera, mount: CameraMount, *,
                 descriptor: DescriptorBackend | None = None, predictor: WaypointPredictor | None = None,
                 segmenter: Segmenter | None = None, tracker_factory: Callable[..., Tracker] | None = None,
                 control_period_s: float = 0.2) -> None:
        """Build the stages ``config`` selects (from the registries) unless they are given built (a tracker
        is built at every replan: ``tracker_factory`` takes the registry's factory signature); one agent
        serves any number of episodes (:meth:`reset` starts one)."""
        require_implemented(config)
        self.config, self.camera, self.mount = config, camera, mount
        self.dt = control_period_s
        self.vpr = descriptor or make_descriptor(config.vpr)
        self.predictor = predictor or make_predictor(config.prediction, camera)
        self.segmenter = segmenter or make_segmenter(config.perception, camera, mount)
        self.planner = FalcoPlanner(config.planner, np.degrees(camera.hfov_rad))
        self.follower = PathFollower(config.planner, control_period_s)
        self.obstacles = ObstacleMemory(config.planner)
        self.trail = Trail(config.planner.trail_tolerance_m, config.planner.robot_radius_m + config.planner.cell_m,
                           control_period_s=control_period_s)
        self.back_off = BackOff(config.planner, self.trail, control_period_s)
        self.awareness = PeopleAwareness(config.avoidance, config.planner.robot_radius_m,
                                         self.trail) if config.avoidance.enabled else None
        self.tracker_factory = tracker_factory or functools.partial(TRACKERS.make, config.localization.tracker)
        if tracker_factory is None and getattr(TRACKERS.factory(config.localization.tracker), "needs_distances", False) \
                and not hasattr(self.predictor, "distances"):
            raise ValueError(f"the {config.localization.tracker} tracker needs a predictor with a distance head "
                             f"(gnm, gnm-sim, vint, nomad); {self.predictor.name} has none")
        self.guard = SensorGuard(config.safety, camera, mount, config.planner.horizon_r0_m)
        self._stuck_cycles = round(config.planner.stuck_timeout_s / control_period_s)
        self._wait_limit_cycles = round(config.avoidance.wait_timeout_s / control_period_s)
        self.arrival = GoalArrival(config.localization, camera, mount, min_height_m=config.planner.min_height_m,
                                   max_height_m=config.planner.max_height_m,
                                   turn_rate_radps=config.planner.max_yaw_rate_radps, control_period_s=control_period_s)
        self.topomap: TopoMap | None = None
        self._reset_error: str | None = "call reset(map, goal_node) before step()"

    @classmethod
    def from_preset(cls, name: str, camera: PinholeCamera, mount: CameraMount, **kwargs) -> EgoNavAgent:
        return cls(preset(name), camera, mount, **kwargs)

    # ------------------------------------------------------------------------------------ maps and goals
    def prepare_map(self, topomap: TopoMap) -> TopoMap:
        """The map with the descriptors of this agent's place recognition (its own when it holds them,
        computed otherwise): what :meth:`reset` and :meth:`find_goal` need."""
        d = topomap.descriptors
        if d is not None and d.backend == self.vpr.name and d.dim == self.vpr.dim:
            return topomap
        return topomap.with_descriptors(describe_map(topomap, self.vpr))

    def find_goal(self, topomap: TopoMap, image: np.ndarray) -> GoalMatch:
        """The node of ``topomap`` that the goal image (H×W×3 uint8) shows, by this agent's place recognition over
        the whole map; raises :class:`~egonav.localization.goal.AmbiguousGoalError` naming the candidates when
        several places match about equally (see :func:`~egonav.localization.goal.find_goal_node`)."""
        return find_goal_node(self.prepare_map(topomap), image, self.vpr)

    # ------------------------------------------------------------------------------------ episode
    def reset(self, topomap: TopoMap, goal_node: int, start_node: int | None = None) -> None:
        """Prepare for navigating to ``goal_node``. Without ``start_node`` the first observation is
        localized against the whole map (sequence localization with one keyframe). If it raises, ``step``
        refuses to run until a reset succeeds."""
        self._reset_error = "the last reset(map, goal_node) failed; call reset again before step()"
        topomap._check_node(goal_node)
        if topomap.num_nodes < 2:
            raise ValueError("navigation needs a map of at least 2 nodes")
        self.topomap, self.goal = topomap, int(goal_node)
        self.nodes = NodeDescriptors.for_backend(topomap, self.vpr)
        self.localizer = SequenceLocalizer(topomap, self.nodes, self.config.localization)
        closed_loop = self.config.localization.recovery_mode == "closed-loop"
        self.recovery = (ClosedLoopRecovery if closed_loop else Recovery)(self.localizer, self.config.localization,
                                                                          control_period_s=self.dt)
        self.tracker = None
        if start_node is not None:
            self._replan(int(start_node))
        self.predictor.reset()
        self.segmenter.reset()
        self.planner.reset()
        self.obstacles.reset()
        self._cloud: tuple[Observation, np.ndarray] | None = None  # the cycle's obstacle cloud, memory merged
        self.follower.reset()
        self.trail.reset()
        self.back_off.reset()
        self.guard.reset()
        if self.awareness is not None:
            self.awareness.reset()
        self._last_command, self._last_track, self._turned_rad = Command.stop(), None, 0.0
        self._last_odometry: Odometry | None = None
        self._dead_reckoned = Pose2D.identity()  # odometry (or the commands) integrated since the reset
        self._map_yaw_offset: float | None = None  # map heading − dead-reckoned heading, where a tracker estimates it
        self._blocked_cycles = 0
        self._waiting_cycles = 0
        self.arrival.reset()
        self._pushed: Observation | None = None  # the observation last given to the predictor
        self._current: Observation | None = None
        self._reset_error = None

    def _replan(self, node: int) -> None:
        """A new Γ from ``node``; a tracker that estimates the pose keeps the heading it had (with the
        odometry since) instead of taking it again from a view."""
        path = self.topomap.shortest_path(node, self.goal, weight="hops")
        extra = {}
        if self.tracker is not None and self.tracker.estimates_pose and self._map_yaw_offset is not None:
            extra["prior_heading_rad"] = self._dead_reckoned.yaw + self._map_yaw_offset
        self.tracker = self.tracker_factory(path, self.nodes, self.config.localization,
                                            path_views=views_along(self.topomap, path), topomap=self.topomap, **extra)
        if getattr(self.tracker, "needs_distances", False):
            self.tracker.distances = self._temporal_distances
        self.arrival.reset()

    # --------------------------------------------------------------------------------------- step
    def step(self, obs: Observation, *, now_s: float | None = None) -> tuple[Command, StepTrace]:
        """One control cycle on ``obs``. ``now_s`` is the controller's clock in the observation's time base
        (the age check of the sensor guard needs it; without it the observation counts as fresh)."""
        if self._reset_error is not None:
            raise RuntimeError(self._reset_error)
        if not isinstance(obs, Observation):
            raise TypeError(f"step() takes an Observation, got {type(obs).__name__}")
        ms: dict[str, float] = {}
        t0 = time.perf_counter()
        depth = clean_depth(obs.depth)
        if depth is not obs.depth:
            obs = dataclasses.replace(obs, depth=depth)
        moving = abs(self._last_command.v_mps) > 1e-3 or abs(self._last_command.omega_radps) > 1e-3
        fault = self.guard.check(obs, moving=moving, now_s=now_s)
        if fault is not None:
            return self._hold(obs, fault, ms)
        self._current = obs
        descriptor = self.vpr.describe([obs.rgb])[0]
        if self.tracker is None:
            self._replan(self.localizer.match(descriptor[None]).node)
        motion = self._motion(obs)
        if self.recovery.phase is not Phase.TRACKING:
            return self._recovering(descriptor, obs, ms, t0)
        if (self._turning_in_place() or self._last_command.v_mps < 0) and self._last_track is not None \
                and not self.tracker.estimates_pose:
            # views turned away from the route say nothing about progress along it, nor do those of a short
            # reverse (backing off, or away from a person), which the index cannot follow: keep the match and
            # account for the commanded rotation instead
            track = self._last_track
            self._turned_rad += self._last_command.omega_radps * self.dt
        else:
            track = self.tracker.step(descriptor, motion, functools.partial(self._compass, obs.rgb))
            self._turned_rad = 0.0
        self._last_track = track
        ms["localization"] = 1e3 * (time.perf_counter() - t0)
        if track.jump and self.config.localization.recovery:
            self.recovery.start(track.matched_node)
            return self._recovering(descriptor, obs, ms, t0, track)
        if self.tracker.estimates_pose:
            self._map_yaw_offset = track.pose.yaw - self._dead_reckoned.yaw
        if isinstance(self.recovery, ClosedLoopRecovery):
            self.recovery.record_pose(self._dead_reckoned, track.confident and not track.jump, track.matched_node)
        arrival = None
        if track.reached_goal or self.arrival.active:  # a check once begun decides, wherever the track goes meanwhile
            arrival = self._arrival_step(obs, track, track.matched_view if track.reached_goal else self.arrival.goal_view)
            ms["localization"] = 1e3 * (time.perf_counter() - t0)  # the registration included
            if arrival.action != "home":
                return self._at_goal(arrival, descriptor, obs, ms, t0, track)
        command, trace_parts = self._navigate(obs, track, ms, None if arrival is None else arrival.goal_xy)
        plan = trace_parts.get("plan")
        if arrival is None and plan is not None and plan.status == "arrived":
            # the waypoint toward the goal node is reached before the track is: the check decides from here on
            arrival = self._arrival_step(obs, track, self._poses(track)[2])
            if arrival.action != "home":
                return self._at_goal(arrival, descriptor, obs, ms, t0, track)
        status = plan.status if plan is not None else None
        self._blocked_cycles = self._blocked_cycles + 1 if status == "blocked" else 0
        self._waiting_cycles = self._waiting_cycles + 1 if status == "wait" else 0
        if self._blocked_cycles > self._stuck_cycles:
            return self._finish(obs, Command.stop(), ms, "stuck: every path blocked", track)
        if self._waiting_cycles > self._wait_limit_cycles:
            return self._finish(obs, Command.stop(), ms, "stuck: waited for a person too long", track)
        self.recovery.record(command)
        self._last_command = command
        return command, StepTrace(obs.time_s, Phase.TRACKING, command, track, stage_ms=ms, arrival=arrival,
                                  **trace_parts)

    def _push(self, obs: Observation) -> None:
        """Give the predictor the current frame, once per observation."""
        if self._pushed is not obs:
            self.predictor.push(obs.rgb, obs.time_s)
            self._pushed = obs

    def _temporal_distances(self, views: list[int]) -> np.ndarray:
        """The predictor's temporal distance from the current frame to each map view (a distance tracker's input)."""
        self._push(self._current)
        return self.predictor.distances([self.topomap.views[v].rgb for v in views])

    def _motion(self, obs: Observation) -> Motion:
        """The motion since the last cycle: the odometry increment where both readings exist, else the last
        command dead-reckoned over one period."""
        last, self._last_odometry = self._last_odometry, obs.odometry
        advance = self._last_command.v_mps * self.dt / self.config.topomap.node_spacing_m
        if last is not None and obs.odometry is not None:
            motion = Motion(advance, obs.odometry.increment_since(last), measured=True)
        else:
            motion = Motion(advance, self._last_command.increment(self.dt))
        self._dead_reckoned = self._dead_reckoned @ motion.increment
        return motion

    def _compass(self, rgb: np.ndarray, view: int) -> float:
        """The current image's heading relative to map view ``view`` (rad; the visual compass)."""
        return heading_offset(rgb, self.topomap.views[view].rgb, self.camera.fx)

    def _hold(self, obs: Observation, fault: SensorFault, ms: dict) -> tuple[Command, StepTrace]:
        """Stand still: no stage sees this observation; speed ramps up from zero once data is valid again.
        Time that went backwards (a restarted camera) also clears the predictor's frame history."""
        if fault.kind == "time-backwards":
            self.predictor.reset()
            self._pushed = None
        self.follower.reset()
        self._last_command = Command.stop()
        return self._last_command, StepTrace(obs.time_s, Phase.HOLDING, self._last_command, stage_ms=ms,
                                             hold_reason=fault.message)

    def _poses(self, track: TrackStep) -> tuple[Pose2D, Pose2D, int]:
        """The robot's pose (the tracker's estimate where it has one; else the matched node's position with
        the heading of the view that matched), turned by the in-place rotation commanded since the match was
        held; the subgoal pose, and the subgoal view that faces the way from the robot (the image given to
        the predictor)."""
        tm = self.topomap
        if track.pose is None:
            x, y = tm.poses[track.matched_node, :2]
            matched = Pose2D(float(x), float(y), tm.views[track.matched_view].yaw + self._turned_rad)
        else:
            x, y = track.pose.x, track.pose.y
            matched = Pose2D(x, y, track.pose.yaw + self._turned_rad)
        sx, sy = tm.poses[track.subgoal_node, :2]
        bearing = np.arctan2(sy - y, sx - x) if np.hypot(sx - x, sy - y) > 1e-6 else matched.yaw
        best = tm.view_facing(track.subgoal_node, bearing)
        return matched, Pose2D(float(sx), float(sy), tm.views[best].yaw), best

    def _arrival_step(self, obs: Observation, track: TrackStep, view: int) -> ArrivalStep:
        """The arrival check at the goal node's map view ``view`` (``localization.arrival``): stop at once with the
        paper's rule or where the goal view has no depth of this camera's size; else the registration of the
        depth to the goal view's decides."""
        goal_depth = self.topomap.views[view].depth
        if self.config.localization.arrival == "tracker" or goal_depth is None or goal_depth.shape != obs.depth.shape:
            return ArrivalStep("stop")
        return self.arrival.step(obs.depth, goal_depth, view, self._dead_reckoned)

    def _at_goal(self, arrival: ArrivalStep, descriptor, obs, ms, t0, track) -> tuple[Command, StepTrace]:
        """Stop, turn looking for the goal view, or recover from the wrong match (``arrival.action``)."""
        if arrival.action == "stop":
            return self._finish(obs, Command.stop(), ms, "goal reached", track, arrival)
        if arrival.action == "search":  # a search turn is not recorded: a backtrack replays the drive before it
            self._last_command = Command(0.0, arrival.omega_radps)
            self.follower.sent(self._last_command)  # the next brake or ramp starts from standing
            return self._last_command, StepTrace(obs.time_s, Phase.TRACKING, self._last_command, track, stage_ms=ms,
                                                 arrival=arrival)
        if self.config.localization.recovery:
            self.recovery.start(track.matched_node)
            return self._recovering(descriptor, obs, ms, t0, track)
        return self._finish(obs, Command.stop(), ms, "goal reached (not registered)", track, arrival)

    def _turning_in_place(self) -> bool:
        c, loc = self._last_command, self.config.localization
        return abs(c.v_mps) < loc.turn_max_speed_mps and abs(c.omega_radps) > loc.turn_min_rate_radps

    def _recovering(self, descriptor, obs, ms, t0, track=None) -> tuple[Command, StepTrace]:
        if self.config.planner.kind == "falco":
            self._obstacle_cloud(obs)  # the memory sees the frames of a backtrack too
        result = self._recovery_step(descriptor, obs)
        if result.command == self.recovery.creep:
            result = self.recovery.creep_instead(self._creep_command(obs))
            if self.recovery.phase is Phase.BACKTRACKING:  # a full turn found no free way: the next try at once
                result = self._recovery_step(descriptor, obs)
        ms["localization"] = 1e3 * (time.perf_counter() - t0)
        if result.phase is Phase.FAILED:
            return self._finish(obs, Command.stop(), ms, "recovery failed: localization lost", track)
        if result.relocalized_node is not None:
            self._replan(result.relocalized_node)
            self.predictor.reset()
            self._pushed = None
        command = result.command or Command.stop()
        self.follower.sent(command)
        self._last_command = command
        self._last_track = None
        return command, StepTrace(obs.time_s, result.phase, command, track, stage_ms=ms)

    def _recovery_step(self, descriptor: np.ndarray, obs: Observation) -> RecoveryStep:
        """One step of the recovery machine; closed-loop targets are driven to by the planner, which checks
        the way against the depth."""
        if not isinstance(self.recovery, ClosedLoopRecovery):
            return self.recovery.step(descriptor, self._room_behind_m(obs))
        result = self.recovery.step(descriptor, self._dead_reckoned)
        if result.target is None:
            return result
        plan = self.planner.plan(self._obstacle_cloud(obs), result.target, default_params(self.config.planner))
        return dataclasses.replace(result, command=self.follower.command(plan, result.target))

    def _room_behind_m(self, obs: Observation) -> float:
        """How far (m) the robot may reverse straight before its disc (radius + one cell) touches an obstacle point
        it knows of (inf without the Falco planner)."""
        if self.config.planner.kind != "falco":
            return math.inf
        return reverse_clearance_m(self._known_obstacles(obs), self.trail.clearance_m)

    def _known_obstacles(self, obs: Observation) -> np.ndarray:
        """Every obstacle point (base frame) the agent knows of: the planner's cloud and the remembered points the
        memory keeps without recalling them."""
        return np.concatenate([self._obstacle_cloud(obs), self.obstacles.unrecalled])

    def _obstacle_cloud(self, obs: Observation) -> np.ndarray:
        """The planner's obstacle points for ``obs`` (base frame): its depth's cloud with the remembered points it
        cannot see (``planner.memory_s``); computed once per observation."""
        if self._cloud is None or self._cloud[0] is not obs:
            cloud = obstacle_cloud(obs.depth, obs.camera, obs.mount, self.config.planner)
            self._cloud = obs, self.obstacles.merge(cloud, obs.depth, obs.camera, obs.mount, self._dead_reckoned,
                                                    obs.time_s)
        return self._cloud[1]

    def _creep_command(self, obs: Observation) -> Command:
        """The recovery's creep: along the planner's free path toward ``creep_probe_m`` straight ahead, at the
        creep speed; where no path is free, an in-place turn toward the more open side (a straight creep once a
        curved path was free drove into the obstacle it curved around)."""
        loc, planner = self.config.localization, self.config.planner
        target = np.array([loc.creep_probe_m, 0.0])
        plan = self.planner.plan(self._obstacle_cloud(obs), target, dataclasses.replace(default_params(planner),
                                                                    speed_mps=loc.creep_speed_mps))
        self.planner.reset()
        if plan.status == "path":
            return self.follower.command(plan, target, stop_at_end=False)
        side = (plan.escape_sign if plan.status == "blocked" else 0.0) or 1.0
        return Command(0.0, side * planner.max_yaw_rate_radps)

    def _backing_away(self, plan, people: People, cloud: np.ndarray) -> Command | None:
        """Reverse when no path is free and a person closes in, as far as the way back is known and clear of
        ``cloud`` (None: follow the plan, which yields where a path is free)."""
        if plan.status == "path" or not self.awareness.closing_in(people):
            return None
        speed = self.config.avoidance.back_away_speed_mps
        if self.awareness.back_away_room_m(self._dead_reckoned, cloud) < speed * self.dt:
            return None
        return self.follower.back(speed)

    def _finish(self, obs, command, ms, reason, track, arrival=None) -> tuple[Command, StepTrace]:
        return command, StepTrace(obs.time_s, self.recovery.phase, command, track, stage_ms=ms, done=True,
                                  stop_reason=reason, arrival=arrival)

    def _navigate(self, obs: Observation, track: TrackStep, ms: dict,
                  homing: np.ndarray | None = None) -> tuple[Command, dict]:
        """Predict, refine and plan one cycle; ``homing`` (base frame, m), where the arrival check registered the
        goal view, replaces the predicted waypoint."""
        c = self.config
        t = time.perf_counter()
        matched, subgoal, subgoal_view = self._poses(track)
        self._push(obs)
        # within the compass's range the matched image tells the heading; beyond it the commanded turn does
        compass = track.pose is None and abs(self._turned_rad) < c.prediction.compass_range_rad
        if compass:
            matched = Pose2D(matched.x, matched.y, matched.yaw - self._turned_rad)
        query = SubgoalQuery(self.topomap.views[subgoal_view].rgb, matched, subgoal,
                             self.topomap.views[track.matched_view].rgb if compass else None)
        prediction = self.predictor.predict(query)
        ms["prediction"] = 1e3 * (time.perf_counter() - t)
        waypoint, refinement = prediction.waypoint, None
        if homing is not None:  # the goal view's position, toward which the refinement's coherence also points
            waypoint = np.array([homing[0], homing[1], math.atan2(homing[1], homing[0])])
            subgoal = matched @ Pose2D(*waypoint)
        if c.refinement.enabled:
            t = time.perf_counter()
            segmentation = self.segmenter.segment(obs.rgb, obs.depth, labels=obs.labels)
            grid = birdseye_grid(segmentation, obs.depth, obs.camera, obs.mount, c.perception)
            ms["perception"] = 1e3 * (time.perf_counter() - t)
            t = time.perf_counter()
            refinement = refine_waypoint(waypoint, segmentation, obs.depth, grid, matched, subgoal, c.refinement)
            waypoint = refinement.w_star
            ms["refinement"] = 1e3 * (time.perf_counter() - t)
        t = time.perf_counter()
        parts: dict = {"subgoal_node": track.subgoal_node, "prediction": prediction, "refinement": refinement}
        if refinement is not None:
            parts.update(segmentation=segmentation, grid=grid)
        if c.planner.kind == "direct":
            command = pd_command(waypoint, c.planner.speed_v0_mps, c.planner.max_yaw_rate_radps)
        else:
            if refinement is not None:
                params, g_c, g_d = modulate(refinement.clearance_m, refinement.delta_m, c.refinement.d_safe_m,
                                            c.planner, c.modulation)
            else:
                params, g_c, g_d = default_params(c.planner), 0.0, 0.0
            cloud = self._obstacle_cloud(obs)
            people = self.awareness.observe(grid, obs.time_s, self._dead_reckoned) if self.awareness else None
            # the registered goal view and the goal node are places to stop; a waypoint toward another subgoal,
            # predicted afresh every cycle, is a direction
            stopping = homing is not None or track.subgoal_node == self.goal
            plan = self.planner.plan(cloud, waypoint, params, people, c.avoidance, stop_at_waypoint=stopping)
            if people is not None and plan.status == "blocked" and self.awareness.in_the_way(
                    people, self.camera.hfov_rad / 2):
                plan = dataclasses.replace(plan, status="wait", reason="a person is in the way: wait")
            behind = self._known_obstacles(obs)  # what reversing keeps clear of
            command = self._backing_away(plan, people, behind) if people is not None else None
            back_off = self.back_off.step(plan.status, self._dead_reckoned, behind) if command is None else None
            if back_off is not None:
                command = self.follower.back(back_off)
            if command is None:
                command = self.follower.command(plan, waypoint, stop_at_end=stopping)
            self.trail.drove(self._dead_reckoned, command.v_mps)
            if self.awareness is not None:
                self.awareness.drove(command.v_mps)
            parts.update(params=plan.params, g_c=g_c, g_delta=g_d, plan=plan, people=people)
        ms["planning"] = 1e3 * (time.perf_counter() - t)
        return command, parts
