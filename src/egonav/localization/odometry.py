"""The ``odometry`` tracker (ours, beyond the paper): a belief along Γ moved by wheel odometry.

State: a belief over the arclength s along Γ (cells of ``CELL_M``), and the robot's position p and
heading θ in the map frame. Every cycle:

1. **Motion.** The odometry increment (base frame of the last cycle; dead-reckoned from the command, with
   a larger noise, where the robot has no odometry) is turned into the map frame with θ and moves p; the
   advance of p's nearest point of Γ (its arclength; at a corner that p cuts, more than the
   displacement's component along either segment) shifts the belief (a Gaussian of σ =
   ``motion_sigma_m`` + noise fraction × distance); its rotation turns θ. p's offset from Γ (its distance
   to the nearest point of Γ) decays over ``lateral_decay_m`` of travel along Γ.
2. **Likelihood.** Once the robot has moved ``keyframe_spacing_m`` or turned ``keyframe_turn_rad`` (net)
   since the last weighing (a view seen again while standing, or after turning back, is not new evidence:
   weighing it every cycle would let one aliased view outweigh the odometry), each node of Γ is weighed by
   its best view within ``heading_tolerance_rad`` of θ:
   L = exp(−β·λ·d), d = sqrt(2 − 2·s) of the VPR similarity s, λ calibrated on the first query as PlaceNav's
   filter does (δ = ``bayes_delta``), β = ``likelihood_exponent`` < 1 tempering evidence whose errors
   persist from one view to the next; nodes without such a view take the median likelihood (no evidence);
   every likelihood is raised by ``likelihood_floor`` × the best; cells interpolate between nodes.
3. **Estimate.** s̄ is the belief's mean within two cells of its peak; p is moved by the difference
   between Γ's point at s̄ and Γ's point nearest to p (the belief corrects p along Γ, odometry keeps its
   offset from Γ); the pose is (p, θ). On a weighing cycle that is confident (mass ≥ ``confident_mass``
   within one node spacing of s̄) the visual compass against the matched view, where it reads at most
   ``compass_trust_rad``, corrects θ by ``heading_gain`` of its error.
4. **Collapse.** When the predicted belief's mean (untempered) likelihood stays below ``collapse_evidence``
   of the best node's for ``collapse_cycles`` weighings in a row, the step reports a jump (the agent
   starts its recovery).

The goal is reached when the pose estimate is within ``arrival_radius_m`` of the goal node or, where the
goal view's registration decides the arrival (``arrival: registration``), as soon as Γ's last node is the
nearest to s̄: the estimate's offset from Γ is odometry's alone and drifts (0.45 m off beside the goal in
the demo episode, which then drove past the goal until the step limit), and the registration places the
robot relative to the goal view instead.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from egonav.geometry import Pose2D, wrap_angle
from egonav.localization.base import STILL, LocalizationConfig, Motion, TrackStep, checked_path
from egonav.localization.bayes import likelihood_rate
from egonav.topomap import TopoMap
from egonav.vpr.matching import NodeDescriptors

__all__ = ["CELL_M", "OdometryTracker"]

CELL_M = 0.05
"""Resolution of the belief along Γ (m): a fifth of the default node spacing."""


class OdometryTracker:
    """A belief along Γ (``path``, node ids) from odometry and VPR, and the robot's pose relative to Γ."""

    estimates_pose = True

    def __init__(self, path: np.ndarray, nodes: NodeDescriptors, config: LocalizationConfig, *,
                 path_views: list[np.ndarray] | None = None, topomap: TopoMap | None = None,
                 prior_heading_rad: float | None = None) -> None:
        """``prior_heading_rad``: the robot's heading in the map frame where the agent still knows it (a
        replan after recovery); None: the first cycle takes it from the best-matching view of Γ's first node."""
        path = checked_path(path)
        if topomap is None:
            raise ValueError("the odometry tracker needs the map's node poses (topomap=...)")
        self.path, self.nodes, self.config = path, nodes, config
        self.node_xy = topomap.poses[path, :2].astype(float)
        lengths = np.linalg.norm(np.diff(self.node_xy, axis=0), axis=1)
        self.node_s = np.r_[0.0, np.cumsum(lengths)]
        self.spacing = float(self.node_s[-1] / (len(path) - 1)) if len(path) > 1 and self.node_s[-1] > 0 else 0.25
        self.cell_s = np.arange(0.0, self.node_s[-1] + 0.5 * CELL_M, CELL_M)
        groups = nodes.views_of(path)
        self.view_ids = np.concatenate(groups).astype(np.int64)
        self.view_owner = np.repeat(np.arange(len(path)), [len(g) for g in groups])
        self.view_yaw = np.array([topomap.views[v].yaw for v in self.view_ids])
        self.belief: np.ndarray | None = None
        self.heading = 0.0
        self.prior_heading = prior_heading_rad
        self.xy = self.node_xy[0].copy()
        self.lam: float | None = None
        self._contradictions = 0
        self._since_update = (np.inf, np.inf)  # travel (m) and net turn (rad) since the views last weighed the belief

    @property
    def along_m(self) -> float:
        """s̄: the estimated arclength along Γ (m), the belief's mean within two cells of its peak."""
        peak = int(np.argmax(self.belief))
        near = np.abs(self.cell_s - self.cell_s[peak]) <= 2.5 * CELL_M
        return float(np.average(self.cell_s[near], weights=self.belief[near] + 1e-300))

    def frame_at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Γ's point and unit tangent at arclength ``s`` (the heading's direction for a one-node Γ)."""
        if len(self.path) == 1 or self.node_s[-1] <= 0:
            return self.node_xy[0].copy(), np.array([np.cos(self.heading), np.sin(self.heading)])
        k = int(np.clip(np.searchsorted(self.node_s, s, side="right") - 1, 0, len(self.path) - 2))
        while k > 0 and self.node_s[k + 1] - self.node_s[k] <= 1e-9:
            k -= 1
        segment = self.node_xy[k + 1] - self.node_xy[k]
        length = max(float(np.linalg.norm(segment)), 1e-9)
        t = np.clip((s - self.node_s[k]) / length, 0.0, 1.0)
        return self.node_xy[k] + t * segment, segment / length

    def pose(self) -> Pose2D:
        """The estimated robot pose in the map frame."""
        return Pose2D(float(self.xy[0]), float(self.xy[1]), self.heading)

    def nearest_on_path(self, xy: np.ndarray) -> tuple[float, np.ndarray]:
        """Arclength and point of Γ nearest to ``xy`` (within a metre of s̄ along Γ, where Γ has segments)."""
        if len(self.path) == 1:
            return 0.0, self.node_xy[0].copy()
        along = self.along_m
        near = np.flatnonzero(np.abs(self.node_s[:-1] - along) <= 1.0 + self.spacing)
        a, b = self.node_xy[near], self.node_xy[near + 1]
        ab = b - a
        t = np.clip(((xy - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0.0, 1.0)
        feet = a + t[:, None] * ab
        k = int(np.argmin(np.linalg.norm(feet - xy, axis=1)))
        return float(self.node_s[near[k]] + t[k] * np.linalg.norm(ab[k])), feet[k]

    @property
    def lateral(self) -> float:
        """Signed distance (m) of p from Γ, left of the direction of travel positive."""
        s, foot = self.nearest_on_path(self.xy)
        _, tangent = self.frame_at(s)
        offset = self.xy - foot
        return float(np.hypot(*offset) * np.sign(tangent[0] * offset[1] - tangent[1] * offset[0]))

    # ------------------------------------------------------------------------------------------ cycle
    def step(self, descriptor: np.ndarray, motion: Motion = STILL,
             compass: Callable[[int], float] | None = None) -> TrackStep:
        """Move the belief by ``motion``, weigh it by the current view where that is new evidence, and
        report the match, the pose estimate, a collapse (``jump``) and the goal test."""
        c = self.config
        view_sims = self.nodes.view_similarity(descriptor, self.view_ids).astype(np.float64)
        if self.belief is None:
            self._start(view_sims, compass)
        else:
            self._move(motion)
        node_sims = self._facing_similarity(view_sims)
        travel, turn = self._since_update
        fresh = travel >= c.keyframe_spacing_m or abs(turn) >= c.keyframe_turn_rad
        if fresh:  # a new view: the same view seen again is not new evidence
            self._weigh(node_sims)
            self._since_update = (0.0, 0.0)
        along = self.along_m
        _, foot = self.nearest_on_path(self.xy)
        point, _ = self.frame_at(along)
        self.xy = self.xy + (point - foot)  # the belief places the robot along Γ; odometry its offset from Γ
        m = int(np.argmin(np.abs(self.node_s - along)))
        view = self._view_of(m, view_sims)
        confident = self.belief[np.abs(self.cell_s - along) <= self.spacing].sum() >= c.confident_mass
        if compass is not None and fresh and confident and c.heading_gain > 0:
            offset = compass(int(self.view_ids[view]))
            if abs(offset) <= c.compass_trust_rad:
                measured = self.view_yaw[view] + offset
                self.heading = float(wrap_angle(self.heading + c.heading_gain * wrap_angle(measured - self.heading)))
        pose = self.pose()
        last = len(self.path) - 1
        sub = min(m + c.lookahead_nodes, last)
        raw = int(np.argmax(node_sims)) if np.isfinite(node_sims).any() else m
        reached = pose.distance_to(Pose2D(*self.node_xy[last], 0.0)) <= c.arrival_radius_m \
            or (c.arrival == "registration" and m == last)
        return TrackStep(raw, m, int(self.path[m]), int(self.view_ids[view]), sub, int(self.path[sub]),
                         float(view_sims[view]), self._contradictions >= c.collapse_cycles, bool(reached), pose,
                         bool(confident))

    def _start(self, view_sims: np.ndarray, compass: Callable[[int], float] | None) -> None:
        """First cycle: belief around Γ's first node; the prior heading, else that of the node's best-matching
        view (compass-corrected)."""
        first = np.flatnonzero(self.view_owner == 0)
        view = int(first[np.argmax(view_sims[first])])
        if self.prior_heading is not None:
            self.heading = float(wrap_angle(self.prior_heading))
        else:
            self.heading = float(self.view_yaw[view])
            if compass is not None:
                self.heading = float(wrap_angle(self.heading + compass(int(self.view_ids[view]))))
        belief = np.exp(-0.5 * (self.cell_s / self.config.start_sigma_m) ** 2)
        self.belief = belief / belief.sum()

    def _move(self, motion: Motion) -> None:
        c = self.config
        increment = motion.increment or Pose2D(motion.advance_nodes * self.spacing, 0.0, 0.0)
        fraction = c.odometry_noise_fraction if motion.measured else c.command_noise_fraction
        cos, sin = np.cos(self.heading), np.sin(self.heading)
        displacement = np.array([cos * increment.x - sin * increment.y, sin * increment.x + cos * increment.y])
        # progress along Γ is how far the nearest point of Γ moved, not the displacement's projection on
        # the tangent at s̄: a robot cutting a corner progresses along both of its segments
        before, _ = self.nearest_on_path(self.xy)
        self.xy = self.xy + displacement
        after, foot = self.nearest_on_path(self.xy)
        ds = after - before
        if c.lateral_decay_m > 0:
            self.xy = foot + (self.xy - foot) * float(np.exp(-abs(ds) / c.lateral_decay_m))
        self.heading = float(wrap_angle(self.heading + increment.yaw))
        travel, turn = self._since_update
        # the net turn: turning back shows the views already weighed again
        self._since_update = (travel + float(np.hypot(increment.x, increment.y)), turn + increment.yaw)
        sigma = c.motion_sigma_m + fraction * float(np.hypot(increment.x, increment.y))
        reach = int(np.ceil((abs(ds) + 4.0 * sigma) / CELL_M))
        offsets = np.arange(-reach, reach + 1) * CELL_M
        kernel = np.exp(-0.5 * ((offsets - ds) / sigma) ** 2)
        moved = np.convolve(np.pad(self.belief, reach), kernel / kernel.sum(), mode="same")
        # mass carried beyond either end of Γ stays at that end
        moved[reach] += moved[:reach].sum()
        moved[-reach - 1] += moved[len(moved) - reach:].sum()
        self.belief = moved[reach: len(moved) - reach]
        self.belief /= self.belief.sum()

    def _facing_similarity(self, view_sims: np.ndarray) -> np.ndarray:
        """(N,) each node's best similarity among its views facing the heading (−inf: none does)."""
        facing = np.abs(wrap_angle(self.view_yaw - self.heading)) <= self.config.heading_tolerance_rad
        out = np.full(len(self.path), -np.inf)
        np.maximum.at(out, self.view_owner[facing], view_sims[facing])
        return out

    def _weigh(self, node_sims: np.ndarray) -> None:
        c = self.config
        informative = np.isfinite(node_sims)
        if not informative.any():
            return  # facing away from every view of Γ: the motion alone moves the belief
        distances = np.sqrt(np.maximum(2.0 - 2.0 * node_sims[informative], 0.0))
        if self.lam is None:
            self.lam = likelihood_rate(distances, c.bayes_delta)
        likelihood = np.empty(len(self.path))
        likelihood[informative] = np.exp(-self.lam * distances)
        likelihood[~informative] = np.median(likelihood[informative])
        cells = np.interp(self.cell_s, self.node_s, likelihood) if len(self.path) > 1 else np.full(1, likelihood[0])
        evidence = float(self.belief @ cells) / likelihood.max()
        self._contradictions = self._contradictions + 1 if evidence < c.collapse_evidence else 0
        tempered = cells ** c.likelihood_exponent
        posterior = self.belief * (tempered + c.likelihood_floor * tempered.max())
        self.belief = posterior / posterior.sum()

    def _view_of(self, m: int, view_sims: np.ndarray) -> int:
        """Position (in ``view_ids``) of node m's best view facing the heading, else of its best view."""
        own = np.flatnonzero(self.view_owner == m)
        facing = own[np.abs(wrap_angle(self.view_yaw[own] - self.heading)) <= self.config.heading_tolerance_rad]
        pool = facing if len(facing) else own
        return int(pool[np.argmax(view_sims[pool])])
