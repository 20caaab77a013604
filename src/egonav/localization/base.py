"""The localization stage's shared parts: its configuration, the tracker protocol and registry, one
cycle's result, and the views of Γ's nodes that face along it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from egonav.geometry import Pose2D
from egonav.params import ConfigError, StageConfig, param
from egonav.registry import Registry
from egonav.topomap import TopoMap

__all__ = ["STILL", "TRACKERS", "LocalizationConfig", "Motion", "TrackStep", "Tracker", "checked_path", "views_along"]


TRACKERS = Registry("tracker", "factory(path: array of node ids, nodes: NodeDescriptors, config: "
                    "LocalizationConfig, *, path_views: list of view-id arrays, topomap: TopoMap) -> Tracker")
"""Trackers along Γ by name (``localization.tracker``)."""

TRACKERS.register("window", "egonav.localization.window:PathTracker",
                  doc="VPR over a sliding window along Γ, the clamp m = max(m_raw, m_prev), the jump test")
TRACKERS.register("bayes", "egonav.localization.bayes:BayesTracker",
                  doc="PlaceNav's topological Bayesian filter over Γ (uniform transition window, exp(−λd))")
TRACKERS.register("temporal-distance", "egonav.localization.temporal:TemporalDistanceTracker",
                  doc="the official GNM/ViNT/NoMaD loop: the closest node by the predictor's temporal distance "
                      "within a radius of the last one, the next node as subgoal when close")
TRACKERS.register("odometry", "egonav.localization.odometry:OdometryTracker",
                  doc="belief along Γ moved by odometry, VPR of the views facing the heading, metric pose")


@dataclass(frozen=True)
class Motion:
    """The robot's motion since the last cycle.

    ``advance_nodes``: the commanded forward motion in node spacings (v · period / spacing);
    ``increment``: the motion in the base frame of the last cycle (``last_T_now``, m and rad), from wheel
    odometry when ``measured``, else dead-reckoned from the last command; None: unknown.
    """

    advance_nodes: float = 0.0
    increment: Pose2D | None = None
    measured: bool = False


STILL = Motion()


@runtime_checkable
class Tracker(Protocol):
    """Follows the robot along Γ (``path``, node ids) from one descriptor per cycle.

    ``estimates_pose``: the tracker reports the robot's metric pose every cycle (in-place turns included),
    so the agent neither holds its match while turning nor applies its depth test at the goal.
    """

    path: np.ndarray
    estimates_pose: bool

    def step(self, descriptor: np.ndarray, motion: Motion = STILL,
             compass: Callable[[int], float] | None = None) -> TrackStep:
        """Match the current view after ``motion``. ``compass(view)``, where given, is the current image's
        heading relative to map view ``view`` (rad, CCW), from the images alone."""
        ...


@dataclass(frozen=True)
class LocalizationConfig(StageConfig):
    """Subgoal retrieval, index filtering and recovery."""

    tracker: str = param(
        "window", doc="tracker along Γ, a name of egonav.localization.TRACKERS (built in: 'window', VPR over a "
        "sliding window with the clamp and jump test; 'bayes', "
        "PlaceNav's topological Bayesian filter; 'odometry', a belief moved by wheel odometry, ours; "
        "'temporal-distance', the official GNM/ViNT/NoMaD loop on the predictor's distance head)",
        source="DESIGN.md presets", choices=TRACKERS.names,
    )
    temporal_radius_nodes: int = param(4, doc="temporal-distance tracker: nodes of Γ each side of the last closest "
                                       "node whose distance the predictor estimates", unit="nodes",
                                       source="GNM/ViNT/NoMaD navigate.py --radius 4", lo=0, hi=100)
    close_threshold: float = param(3.0, doc="temporal-distance tracker: below this predicted distance the subgoal "
                                   "is the next node", unit="predicted time steps",
                                   source="GNM/ViNT/NoMaD navigate.py --close-threshold 3", lo=0.0, hi=100.0)
    window_behind_nodes: int = param(2, doc="nodes behind the last index searched by the window matcher",
                                     source="PlaceNav window radius 2", lo=0, hi=100)
    window_ahead_nodes: int = param(
        8, doc="nodes ahead of the last index searched; must exceed j_max so that a jump can be observed",
        source="our choice (2 j_max)", lo=1, hi=1000,
    )
    lookahead_nodes: int = param(
        4, doc="subgoal = node this many steps ahead of the matched node on Γ",
        source="our choice: 1 m at 0.25 m node spacing (PlaceNav's lookahead 1 is one node of about 1 m; "
        "GNM was trained on goals 0.5-2.5 m ahead)", lo=0, hi=50)
    filtering: bool = param(True, doc="clamp m = max(m_raw, m_prev) and detect jumps > j_max",
                            source="paper section III-B")
    recovery: bool = param(True, doc="on a jump > j_max (the odometry tracker: a collapsed belief): backtrack, "
                           "relocalize by sequence VPR, replan", source="paper section III-B")
    j_max: int = param(4, doc="largest plausible forward advance of the index per cycle", unit="nodes",
                       source="paper Table III", lo=1, hi=100)
    backtrack_steps: int = param(10, doc="buffered velocity commands replayed in reverse when recovering",
                                 source="our choice (2 s at 5 Hz)", lo=0, hi=1000)
    sequence_keyframes: int = param(5, doc="keyframes of the short sequence matched against the whole map",
                                    source="our choice", lo=1, hi=100)
    recovery_radius_hops: int = param(
        0, doc="recovery relocalizes among the nodes this many graph steps from the last trusted match, keeping "
        "the best end node of a full sequence even without the margin; 0: the whole map, the margin always applies",
        unit="nodes", source="paper section III-B (the whole map); 24 (6 m at 0.25 m spacing) is our option",
        lo=0, hi=100000)
    keyframe_spacing_m: float = param(0.125, doc="a recovery keyframe is kept after this much replayed or crept motion "
                                      "(the odometry tracker weighs its belief by the views after this much travel)",
                                      unit="m", source="our choice (half the node spacing)", lo=0.01, hi=5.0)
    max_recovery_tries: int = param(3, doc="tries of one recovery before the agent stops safely",
                                    source="our choice", lo=0, hi=100)
    sequence_hops: int = param(2, doc="largest graph step between consecutive keyframes in sequence matching",
                               unit="nodes", source="SeqLoc design h_max ≈ 2", lo=1, hi=10)
    sequence_margin: float = param(
        0.5, doc="accept a sequence match when the best score elsewhere is worse by at least this (z-score units)",
        source="our choice (benchmarks/vpr_eval.py)", lo=0.0, hi=10.0,
    )
    sequence_exclusion_hops: int = param(8, doc="nodes this close (hops) to the best match do not count as 'elsewhere'",
                                         source="SeqLoc design w_excl ≈ 2 j_max", lo=1, hi=100)
    max_sequence_keyframes: int = param(10, doc="keyframes are added up to this many while the match is ambiguous",
                                        source="SeqLoc design (5 → 10 → 20); our cap: 10, i.e. ≤ 1.25 m of creeping",
                                        lo=1, hi=200)

    turn_max_speed_mps: float = param(
        0.05, doc="a command slower than this that also turns faster than turn_min_rate_radps is an in-place turn "
        "(the match is held: views turned away from Γ say nothing about progress along it)", unit="m/s",
        source="our choice", lo=0.0, hi=1.0)
    turn_min_rate_radps: float = param(0.2, doc="see turn_max_speed_mps", unit="rad/s", source="our choice",
                                       lo=0.0, hi=10.0)
    arrival: str = param(
        "registration", doc="when the match reaches the goal node: 'tracker' stops there (the paper's rule); "
        "'registration' first registers the depth to the goal view's and stops within arrival_tolerance_m, drives "
        "there when farther, turns looking for it when it is not in view, and recovers when it is not found",
        source="paper section III-B ('tracker'); 'registration' is ours (docs/localization.md)",
        choices=("registration", "tracker"))
    arrival_tolerance_m: float = param(
        0.5, doc="at the goal node, stop when the current depth registers to the goal view's within this distance",
        unit="m", source="our choice (half the benchmark's success radius)", lo=0.0, lo_open=True, hi=10.0)
    arrival_confirmations: int = param(
        2, doc="a stop needs this many accepted registrations in consecutive cycles, each putting the goal view "
        "within arrival_tolerance_m of where the one before put it (odometry frame); 1 stops on the first",
        source="our choice (a lone registration at the wrong place, 10 m from the goal, accepted while the search "
        "turned: docs/benchmark.md)", lo=1, hi=100)
    arrival_min_overlap: float = param(
        0.5, doc="a registration to the goal view counts when this share of the smaller scan lies within "
        "arrival_inlier_m of the other", source="our choice (egonav.localization.arrival)", lo=0.0, hi=1.0)
    arrival_max_see_through: float = param(
        0.1, doc="… and when neither view sees through more than this share of the other's points",
        source="our choice (egonav.localization.arrival)", lo=0.0, hi=1.0)
    arrival_inlier_m: float = param(0.1, doc="scan points this close after registration coincide", unit="m",
                                    source="our choice (two cells of the scan)", lo=0.0, lo_open=True, hi=1.0)
    arrival_see_through_m: float = param(
        0.2, doc="a point this much nearer than what the view saw in its bearing was seen through", unit="m",
        source="our choice", lo=0.0, lo_open=True, hi=5.0)
    arrival_scan_range_m: float = param(5.0, doc="the registration's scans keep obstacle points within this range",
                                        unit="m", source="our choice", lo=0.5, hi=50.0)
    arrival_cell_m: float = param(0.05, doc="the scans keep one point per floor cell of this size", unit="m",
                                  source="our choice", lo=0.005, hi=1.0)
    arrival_start_back_m: float = param(
        2.25, doc="registration starts from the goal view and every 0.75 m behind it up to this far (the match "
        "may run ahead of the robot)", unit="m", source="our choice", lo=0.0, hi=20.0)
    arrival_search_turn_deg: float = param(
        360.0, doc="at the goal node without a registration, turn in place this far looking for the goal view "
        "before the match counts as wrong", unit="deg", source="our choice (a full turn)", lo=0.0, hi=720.0)
    arrival_timeout_s: float = param(
        30.0, doc="the arrival (registration, homing, search) is given up after this long: the match counts as "
        "wrong", unit="s", source="our choice", lo=0.0, hi=600.0)
    recovery_mode: str = param(
        "replay", doc="how recovery backtracks: 'replay', the buffered commands negated (open loop, the paper's); "
        "'closed-loop', back along the odometry trail to the last confident pose with the planner",
        source="paper section III-B ('replay'); 'closed-loop' is ours (egonav+)", choices=("replay", "closed-loop"))
    closed_loop_backtrack_m: float = param(4.0, doc="closed-loop: the odometry trail kept behind the robot",
                                           unit="m", source="our choice", lo=0.1, hi=100.0)
    closed_loop_timeout_s: float = param(30.0, doc="closed-loop: one recovery try ends after this long", unit="s",
                                         source="our choice", lo=1.0, hi=3600.0)
    creep_speed_mps: float = param(0.1, doc="forward speed while recovery collects more keyframes", unit="m/s",
                                   source="our choice (half of V0)", lo=0.0, lo_open=True, hi=1.0)
    creep_probe_m: float = param(0.6, doc="recovery creeps along the planner's free path toward this far straight "
                                 "ahead (none free: it turns in place)", unit="m", source="our choice", lo=0.0,
                                 lo_open=True, hi=5.0)

    bayes_delta: float = param(10.0, doc="bayes: likelihood ratio δ between a 2.5th- and a 97.5th-percentile match "
                               "(λ = ln δ / (q97.5 − q2.5) of the first query's distances)",
                               source="PlaceNav --filter-delta", lo=1.0, lo_open=True, hi=1e6)
    bayes_window_lower: int = param(-1, doc="bayes: lowest node step of the uniform transition window",
                                    source="PlaceNav --transition-model-window-lower", lo=-100, hi=100)
    bayes_window_upper: int = param(2, doc="bayes: the transition window's steps are lower … upper − 1",
                                    source="PlaceNav --transition-model-window-upper", lo=-99, hi=101)

    odometry_noise_fraction: float = param(
        0.3, doc="odometry: σ of the belief's motion per metre of measured motion (far above the odometry's own "
        "error: it leaves the views room to correct where HOG and odometry disagree)", unit="fraction",
        source="our choice, set on the tuning scenes (0.03: 53.3 %, 0.3: 66.7 % SR over 30 episodes)", lo=0.0, hi=10.0)
    command_noise_fraction: float = param(
        0.3, doc="odometry: the same when the motion is dead-reckoned from the commands (no wheel odometry)",
        unit="fraction", source="our choice", lo=0.0, hi=10.0)
    motion_sigma_m: float = param(0.01, doc="odometry: σ added to the belief's motion every cycle", unit="m",
                                  source="our choice", lo=0.001, hi=5.0)
    start_sigma_m: float = param(0.5, doc="odometry: σ of the first belief around Γ's first node", unit="m",
                                 source="our choice (two node spacings)", lo=0.01, hi=100.0)
    heading_tolerance_rad: float = param(
        0.8, doc="odometry: a node's views within this of the estimated heading weigh the belief (none: that node "
        "is not weighed this cycle)", unit="rad", source="our choice (the 90° field of view's half, and a margin)",
        lo=0.05, hi=3.15)
    likelihood_exponent: float = param(
        0.3, doc="odometry: the likelihood exp(−λd) is raised to this power (consecutive views err alike: "
        "counting each as independent evidence would let an aliased place outweigh the odometry)",
        source="our choice", lo=0.0, hi=1.0)
    likelihood_floor: float = param(0.05, doc="odometry: every node's likelihood is raised by this fraction of the "
                                    "best one (one misleading view cannot empty the belief)", source="our choice",
                                    lo=0.0, hi=1.0)
    confident_mass: float = param(0.5, doc="odometry: a match is confident when the belief holds this much mass "
                                  "within one node of its peak (the visual compass then corrects the heading)",
                                  source="our choice", lo=0.0, lo_open=True, hi=1.0)
    heading_gain: float = param(0.05, doc="odometry: fraction of the visual compass's heading error corrected per "
                                "confident weighing", source="our choice", lo=0.0, hi=1.0)
    compass_trust_rad: float = param(0.15, doc="odometry: a compass reading larger than this is not used (the "
                                     "compass searches ±22° and saturates on views that do not overlap)", unit="rad",
                                     source="our choice", lo=0.0, hi=1.0)
    keyframe_turn_rad: float = param(0.3, doc="odometry: the views weigh the belief again after this much net "
                                     "turning (or keyframe_spacing_m of travel)", unit="rad", source="our choice", lo=0.01,
                                     hi=6.3)
    lateral_decay_m: float = param(
        8.0, doc="odometry: the lateral offset from Γ estimated by odometry decays over this much travel along Γ "
        "(the robot follows Γ; heading errors otherwise accumulate into it); 0: no decay", unit="m",
        source="our choice", lo=0.0, hi=1000.0)
    collapse_evidence: float = param(
        0.2, doc="odometry: a cycle contradicts the belief when the predicted belief's mean likelihood is below "
        "this fraction of the best node's", source="our choice", lo=0.0, hi=1.0)
    collapse_cycles: int = param(10, doc="odometry: this many contradicting cycles in a row collapse the belief "
                                 "(recovery starts)", source="our choice (2 s at 5 Hz)", lo=1, hi=10000)
    arrival_radius_m: float = param(0.3, doc="odometry: the goal is reached when the pose estimate is this close "
                                    "to the goal node", unit="m", source="our choice", lo=0.01, hi=10.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.filtering and self.window_ahead_nodes <= self.j_max:
            raise ConfigError(
                "window_ahead_nodes",
                f"got {self.window_ahead_nodes}; allowed: an integer > j_max ({self.j_max}) so that a jump is observable",
            )
        if self.bayes_window_upper <= self.bayes_window_lower:
            raise ConfigError("bayes_window_upper", f"got {self.bayes_window_upper}; allowed: an integer > "
                              f"bayes_window_lower ({self.bayes_window_lower})")


# --------------------------------------------------------------------------------------------- tracking


@dataclass(frozen=True)
class TrackStep:
    """One tracking cycle. Indices are positions along Γ; nodes are map node ids.

    ``jump`` is True when the tracker lost the robot: m_raw exceeded m_prev by more than j_max (the index
    was not moved then), or the odometry tracker's belief collapsed. ``pose`` is the robot's pose in the map
    frame where the tracker estimates it (the odometry tracker; the benchmark's localization oracle); None:
    the agent takes the matched node's position and the matched view's heading. ``confident``: the match
    is trusted as an anchor for closed-loop recovery (every match that is not a jump, for the trackers
    without a confidence of their own).
    """

    m_raw: int
    m: int
    matched_node: int
    matched_view: int
    subgoal_index: int
    subgoal_node: int
    similarity: float
    jump: bool
    reached_goal: bool
    pose: Pose2D | None = None
    confident: bool = True


def checked_path(path, start_index: int = 0, num_nodes: int | None = None) -> np.ndarray:
    """Γ as a non-empty 1-D int64 array of node ids (within 0 … num_nodes − 1 when given) on which
    ``start_index`` lies; ValueError naming what is wrong otherwise (every tracker's constructor check)."""
    path = np.asarray(path, dtype=np.int64)
    if path.ndim != 1 or len(path) == 0:
        raise ValueError("the path Γ must be a non-empty 1-D array of node ids")
    if num_nodes is not None and (path.min() < 0 or path.max() >= num_nodes):
        raise ValueError(f"the path Γ names nodes outside the map (0..{num_nodes - 1})")
    if not 0 <= start_index < len(path):
        raise ValueError(f"start index {start_index} is outside the path of {len(path)} nodes")
    return path


def views_along(topomap: TopoMap, path: np.ndarray, tolerance_rad: float = np.pi / 2) -> list[np.ndarray]:
    """For each node of Γ, its views recorded facing along Γ (within ±90° of the bearing to the next
    node; the last node uses the bearing from the previous one); all its views when none does."""
    out = []
    xy = topomap.poses[:, :2]
    for i, node in enumerate(path):
        a, b = (node, path[i + 1]) if i + 1 < len(path) else (path[i - 1], node) if len(path) > 1 else (node, node)
        views = np.array(topomap.views_of(int(node)), dtype=np.int64)
        if a == b:
            out.append(views)
            continue
        bearing = np.arctan2(*(xy[b] - xy[a])[::-1])
        yaws = np.array([topomap.views[v].yaw for v in views])
        facing = views[np.abs((yaws - bearing + np.pi) % (2 * np.pi) - np.pi) <= tolerance_rad]
        out.append(facing if len(facing) else views)
    return out
