"""Recovery when the tracker loses the robot: backtrack, relocalize by sequence matching, replan.

* :class:`Recovery` (the paper's, ``recovery_mode: replay``): backtrack by replaying the buffered commands
  in reverse (open loop);
* :class:`ClosedLoopRecovery` (``closed-loop``, egonav+): drive back along the odometry trail to the last
  confident pose with the planner (collision-checked), face the heading recorded there, then relocalize.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from egonav.geometry import Pose2D, wrap_angle
from egonav.localization.base import LocalizationConfig
from egonav.localization.sequence import SequenceLocalizer, SequenceMatch
from egonav.observation import Command
from egonav.trace import Phase

__all__ = ["ClosedLoopRecovery", "Recovery", "RecoveryStep"]


@dataclass(frozen=True)
class RecoveryStep:
    """What the recovery machine wants this cycle: a command to execute (None: none of its own), or a
    ``target`` (base-frame x, y in m) for the planner to drive to, and the node it relocalized to (set
    once, when relocalization succeeds)."""

    phase: Phase
    command: Command | None
    relocalized_node: int | None = None
    match: SequenceMatch | None = None
    target: np.ndarray | None = None


class Recovery:
    """Backtrack, relocalize by sequence matching, hand back the node to replan from; or give up.

    While TRACKING, every executed command is recorded in a buffer of ``backtrack_steps``. ``start()``
    switches to BACKTRACKING: each cycle replays the newest buffered command negated (until a reversing one would
    bring the robot into an obstacle it knows of behind it: our safety addition), and the view is
    kept as a keyframe whenever the replayed motion has covered ``keyframe_spacing_m``. When the buffer is
    empty, RELOCALIZING matches the keyframes against the whole map; an ambiguous match creeps forward
    slowly collecting more keyframes (up to ``max_sequence_keyframes``; the agent steers the creep along a
    free path, or turns in place where none is free, and reports it by :meth:`creep_instead`; in-place
    turns of a full circle end the try). When the search is restricted to the neighbourhood of the last
    trusted match (``recovery_radius_hops`` > 0), the best end node of a full sequence is kept
    even without the margin. Success returns to TRACKING with the recovered node; a try that ends
    ambiguous counts against ``max_recovery_tries``, after which the phase is FAILED and the agent stops.
    """

    def __init__(self, localizer: SequenceLocalizer, config: LocalizationConfig, *, control_period_s: float) -> None:
        self.localizer, self.config = localizer, config
        self.creep = Command(config.creep_speed_mps, 0.0)
        self.dt, self.spacing = control_period_s, config.keyframe_spacing_m
        self.phase = Phase.TRACKING
        self.tries = 0
        self._buffer: deque[Command] = deque(maxlen=max(config.backtrack_steps, 1))
        self._keyframes: list[np.ndarray] = []
        self._travel = 0.0
        self._target = config.sequence_keyframes
        self._turned = 0.0
        self._prior: np.ndarray | None = None

    def record(self, command: Command) -> None:
        """Remember a command executed while tracking."""
        if self.phase is Phase.TRACKING and self.config.backtrack_steps > 0:
            self._buffer.append(command)

    def start(self, last_node: int | None = None) -> None:
        """A jump was detected: begin a recovery try (or fail when the tries are used up). ``last_node`` is
        the last trusted match; relocalization then searches within ``recovery_radius_hops`` of it (when
        that is > 0; else the whole map)."""
        if last_node is not None and self.config.recovery_radius_hops > 0:
            self._prior = self.localizer.nodes_within(last_node, self.config.recovery_radius_hops)
        if self.tries >= self.config.max_recovery_tries:
            self.phase = Phase.FAILED
            return
        self.tries += 1
        self.phase = Phase.BACKTRACKING
        self._keyframes, self._travel, self._target = [], 0.0, self.config.sequence_keyframes
        self._turned = 0.0  # turned in place (rad) this try because the creep was blocked

    def creep_instead(self, command: Command) -> RecoveryStep:
        """The agent executes ``command`` in place of this cycle's creep (steering along a free path, or turning in
        place where none is free): the keyframes' travel counts its speed, not the creep's; after in-place turns
        adding up to a full turn within one try, the try cannot go on (:meth:`abandon`)."""
        self._travel = max(self._travel + (abs(command.v_mps) - abs(self.creep.v_mps)) * self.dt, 0.0)
        if abs(command.v_mps) < 1e-3:
            self._turned += abs(command.omega_radps) * self.dt
            if self._turned > 2 * np.pi:
                return self.abandon()
        return RecoveryStep(self.phase, command)

    def abandon(self) -> RecoveryStep:
        """The current try cannot go on (its creep turned a full circle without a free way, or a closed-loop try
        ran out of time): begin the next try, or fail."""
        self.phase = Phase.TRACKING
        self.start()
        return RecoveryStep(self.phase, Command.stop())

    def step(self, descriptor: np.ndarray, room_behind_m: float = math.inf) -> RecoveryStep:
        """Advance the machine with the current view's descriptor. ``room_behind_m``: how far (m) the robot may
        reverse before it touches an obstacle it knows of; a backtrack whose next replayed command would reverse
        further ends there and relocalizes from where it stands."""
        if self.phase in (Phase.TRACKING, Phase.FAILED):
            return RecoveryStep(self.phase, Command.stop() if self.phase is Phase.FAILED else None)
        if not self._keyframes or self._travel >= self.spacing:
            self._keyframes.append(np.asarray(descriptor, dtype=np.float32))
            self._travel = 0.0
        if self.phase is Phase.BACKTRACKING:
            if self._buffer and self._buffer[-1].v_mps * self.dt > room_behind_m:
                self._buffer.clear()  # the way back is no longer clear: no more replay
            if self._buffer:
                cmd = self._buffer.pop()
                self._travel += abs(cmd.v_mps) * self.dt
                return RecoveryStep(self.phase, Command(-cmd.v_mps, -cmd.omega_radps))
            self.phase = Phase.RELOCALIZING
        return self._relocalize()

    def _relocalize(self, fallback_node: int | None = None) -> RecoveryStep:
        """Match the keyframes once there are enough; creep forward for more while ambiguous. A try that ends
        ambiguous relocalizes to ``fallback_node`` where one is known, else begins the next try."""
        if len(self._keyframes) >= min(self._target, self.config.max_sequence_keyframes):
            match = self.localizer.match(np.stack(self._keyframes), self._prior)
            settled = self._prior is not None and len(self._keyframes) >= self.config.max_sequence_keyframes
            if match.accepted or settled:  # near the last trusted match, the best of a full sequence is kept
                self.phase = Phase.TRACKING
                self.tries = 0  # the tries count within one recovery
                self._buffer.clear()
                return RecoveryStep(self.phase, Command.stop(), match.node, match)
            if len(self._keyframes) >= self.config.max_sequence_keyframes:
                if fallback_node is not None:
                    self.phase = Phase.TRACKING
                    self._buffer.clear()
                    return RecoveryStep(self.phase, Command.stop(), fallback_node, match)
                # this try ended ambiguous: begin the next one, or fail when the tries are used up
                self.phase = Phase.TRACKING
                self.start()
                return RecoveryStep(self.phase, Command.stop(), None, match)
            self._target = min(2 * self._target, self.config.max_sequence_keyframes)
        self._travel += abs(self.creep.v_mps) * self.dt
        return RecoveryStep(self.phase, self.creep)


class ClosedLoopRecovery(Recovery):
    """egonav+'s recovery: back to the last confident pose along the odometry trail, then relocalize.

    While tracking, :meth:`record_pose` keeps the dead-reckoned pose (odometry frame) of the last confident
    match (the anchor) and a trail of poses since, one every ``keyframe_spacing_m``, over at most
    ``closed_loop_backtrack_m``. ``start()`` switches to BACKTRACKING: each cycle gives the next trail pose,
    newest first, as a planner target in the current base frame (the planner turns toward a target behind
    and checks every path against the depth); at the trail's end the robot turns to the heading recorded
    there. RELOCALIZING then collects keyframes (creeping forward while ambiguous) and matches them against
    the whole map; a try that stays ambiguous relocalizes to the anchor's node where the trail reached it
    (odometry brought the robot back there), else begins the next try. A try also ends after
    ``closed_loop_timeout_s``. The tries are bounded by ``max_recovery_tries``; then the phase is FAILED.
    """

    REACH_M = 0.15  # a trail pose this close is reached
    HEADING_TOLERANCE_RAD = 0.15  # facing the recorded heading within this starts relocalization
    TURN_GAIN = 1.5  # rad/s per rad of heading error while facing the recorded heading

    def __init__(self, localizer: SequenceLocalizer, config: LocalizationConfig, *, control_period_s: float) -> None:
        super().__init__(localizer, config, control_period_s=control_period_s)
        length = max(int(np.ceil(config.closed_loop_backtrack_m / config.keyframe_spacing_m)), 1)
        self._trail: deque[Pose2D] = deque(maxlen=length)
        self._anchor_node: int | None = None
        self._reaches_anchor = False
        self._route: list[Pose2D] = []
        self._cycles = 0
        self._limit = round(config.closed_loop_timeout_s / control_period_s)

    def record_pose(self, pose: Pose2D, confident: bool, node: int) -> None:
        """Remember a tracking cycle's dead-reckoned pose; ``confident`` makes it the new anchor at ``node``."""
        if self.phase is not Phase.TRACKING:
            return
        if confident:
            self._trail.clear()
            self._trail.append(pose)
            self._anchor_node, self._reaches_anchor = node, True
        elif not self._trail or pose.distance_to(self._trail[-1]) >= self.spacing:
            if len(self._trail) == self._trail.maxlen:
                self._reaches_anchor = False  # the anchor falls off the bounded trail
            self._trail.append(pose)

    def start(self, last_node: int | None = None) -> None:
        super().start(last_node)
        self._route = list(reversed(self._trail))
        self._final = self._trail[0] if self._trail else None
        self._cycles = 0

    def step(self, descriptor: np.ndarray, pose: Pose2D) -> RecoveryStep:
        """Advance the machine with the current view's descriptor and dead-reckoned pose (odometry frame)."""
        if self.phase in (Phase.TRACKING, Phase.FAILED):
            return super().step(descriptor)
        self._cycles += 1
        if self._cycles > self._limit:
            return self.abandon()
        if self.phase is Phase.BACKTRACKING:
            while self._route and pose.distance_to(self._route[0]) < self.REACH_M:
                self._route.pop(0)
            if self._route:
                local = pose.inverse() @ self._route[0]
                return RecoveryStep(self.phase, None, target=np.array([local.x, local.y]))
            error = float(wrap_angle(self._final.yaw - pose.yaw)) if self._final is not None else 0.0
            if abs(error) > self.HEADING_TOLERANCE_RAD:
                return RecoveryStep(self.phase, Command(0.0, float(np.clip(self.TURN_GAIN * error, -1.0, 1.0))))
            self.phase = Phase.RELOCALIZING
            self._keyframes, self._travel = [], 0.0
        if not self._keyframes or self._travel >= self.spacing:
            self._keyframes.append(np.asarray(descriptor, dtype=np.float32))
            self._travel = 0.0
        result = self._relocalize(self._anchor_node if self._reaches_anchor else None)
        if result.relocalized_node is not None:  # the relocalized pose is the next anchor
            self._trail.clear()
            self._trail.append(pose)
            self._anchor_node, self._reaches_anchor = result.relocalized_node, True
        return result
