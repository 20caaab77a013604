"""Localization along the planned path Γ (paper section III-B).

* :class:`PathTracker`: VPR over a sliding window along Γ, the clamp m = max(m_raw, m_prev), jump
  detection (m_raw − m_prev > j_max), the subgoal a fixed number of nodes ahead, goal arrival.
* :class:`SequenceLocalizer`: a short keyframe sequence matched against the whole map by dynamic
  programming over the map graph (start-up and recovery), with a margin test.
* :class:`Recovery`: the explicit recovery state machine (backtrack by replaying buffered commands in
  reverse, relocalize by sequence, replan; give up after a number of tries).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.sparse import csr_matrix, identity
from scipy.sparse.csgraph import dijkstra

from egonav.observation import Command
from egonav.params import ConfigError, StageConfig, param
from egonav.registry import Registry
from egonav.topomap import TopoMap
from egonav.trace import Phase
from egonav.vpr.matching import NodeDescriptors

__all__ = [
    "LocalizationConfig",
    "PathTracker",
    "Recovery",
    "SequenceLocalizer",
    "SequenceMatch",
    "TRACKERS",
    "TrackStep",
    "Tracker",
    "views_along",
]


TRACKERS = Registry("tracker", "factory(path: array of node ids, nodes: NodeDescriptors, config: "
                    "LocalizationConfig, *, path_views: list of view-id arrays) -> Tracker")
"""Trackers along Γ by name (``localization.tracker``)."""

TRACKERS.register("window", "egonav.localization:PathTracker",
                  doc="VPR over a sliding window along Γ, the clamp m = max(m_raw, m_prev), the jump test")


@runtime_checkable
class Tracker(Protocol):
    """Follows the robot along Γ (``path``, node ids) from one descriptor per cycle."""

    path: np.ndarray

    def step(self, descriptor: np.ndarray, advance_nodes: float = 0.0) -> TrackStep:
        """Match the current view; ``advance_nodes`` is the commanded motion since the last cycle in node
        spacings."""
        ...


@dataclass(frozen=True)
class LocalizationConfig(StageConfig):
    """Subgoal retrieval, index filtering and recovery."""

    tracker: str = param(
        "window", doc="tracker along Γ, a name of egonav.localization.TRACKERS (built in: 'window', VPR over a "
        "sliding window with the clamp and jump test; the gnm preset narrows it to GNM's ±4 nodes)",
        source="DESIGN.md presets", choices=TRACKERS.names,
    )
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
    recovery: bool = param(True, doc="on a jump > j_max: backtrack, relocalize by sequence VPR, replan",
                           source="paper section III-B")
    j_max: int = param(4, doc="largest plausible forward advance of the index per cycle", unit="nodes",
                       source="paper Table III", lo=1, hi=100)
    backtrack_steps: int = param(10, doc="buffered velocity commands replayed in reverse when recovering",
                                 source="our choice (2 s at 5 Hz)", lo=0, hi=1000)
    sequence_keyframes: int = param(5, doc="keyframes of the short sequence matched against the whole map",
                                    source="our choice", lo=1, hi=100)
    recovery_radius_hops: int = param(
        24, doc="recovery relocalizes among the nodes this many graph steps from the last trusted match",
        unit="nodes", source="our choice (6 m at 0.25 m spacing; the paper searches the whole map)", lo=1, hi=100000)
    keyframe_spacing_m: float = param(0.125, doc="a recovery keyframe is kept after this much replayed or crept motion",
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
    arrival_depth_margin_m: float = param(
        0.25, doc="at the goal node, drive on while the central depth of the view exceeds the goal view's by more "
        "than this (the paper's distance test where depth allows)", unit="m", source="our choice", lo=0.0, hi=10.0)
    arrival_timeout_s: float = param(5.0, doc="the depth test at the goal node is given up after this long",
                                     unit="s", source="our choice (25 cycles at 5 Hz)", lo=0.0, hi=600.0)
    creep_speed_mps: float = param(0.1, doc="forward speed while recovery collects more keyframes", unit="m/s",
                                   source="our choice (half of V0)", lo=0.0, lo_open=True, hi=1.0)
    creep_probe_m: float = param(0.6, doc="recovery creeps forward only while a straight path this long is free",
                                 unit="m", source="our choice", lo=0.0, lo_open=True, hi=5.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.filtering and self.window_ahead_nodes <= self.j_max:
            raise ConfigError(
                "window_ahead_nodes",
                f"got {self.window_ahead_nodes}; allowed: an integer > j_max ({self.j_max}) so that a jump is observable",
            )


# --------------------------------------------------------------------------------------------- tracking


@dataclass(frozen=True)
class TrackStep:
    """One tracking cycle. Indices are positions along Γ; nodes are map node ids.

    ``jump`` is True when m_raw exceeded m_prev by more than j_max (the index was not moved then).
    ``heading_rad`` is the robot's heading in the map frame where the tracker knows it (the benchmark's
    localization oracle); None: the agent takes the matched view's heading.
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
    heading_rad: float | None = None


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


class PathTracker:
    """Window matching along Γ with the paper's clamp and jump detection. With ``path_views`` a node is
    matched only by its views recorded facing along Γ (see :func:`views_along`)."""

    def __init__(self, path: np.ndarray, nodes: NodeDescriptors, config: LocalizationConfig, start_index: int = 0, *,
                 path_views: list[np.ndarray] | None = None) -> None:
        path = np.asarray(path, dtype=np.int64)
        if path.ndim != 1 or len(path) == 0:
            raise ValueError("the path Γ must be a non-empty 1-D array of node ids")
        if path.min() < 0 or path.max() >= nodes.num_nodes:
            raise ValueError(f"the path Γ names nodes outside the map (0..{nodes.num_nodes - 1})")
        if not 0 <= start_index < len(path):
            raise ValueError(f"start index {start_index} is outside the path of {len(path)} nodes")
        self.path, self.nodes, self.config = path, nodes, config
        self.path_views = path_views
        self.m = int(start_index)
        self._pending = 0.0  # motion (node spacings) not yet reflected in the index

    @property
    def goal_index(self) -> int:
        return len(self.path) - 1

    def window(self) -> tuple[int, int]:
        """[lo, hi] indices along Γ searched this cycle (clipped to the path)."""
        c = self.config
        return max(self.m - c.window_behind_nodes, 0), min(self.m + c.window_ahead_nodes, self.goal_index)

    def step(self, descriptor: np.ndarray, advance_nodes: float = 0.0) -> TrackStep:
        """Match one query descriptor and advance the index.

        ``advance_nodes`` is the motion since the last cycle in node spacings (the commanded forward
        speed × period / spacing); the jump test allows for the motion accumulated since the index last
        moved (at most j_max more nodes), so a match that lagged behind and catches up is not taken for a
        spurious jump.
        """
        c = self.config
        self._pending += max(advance_nodes, 0.0)
        lo, hi = self.window()
        candidates = self.path_views[lo:hi + 1] if self.path_views is not None else self.nodes.views_of(self.path[lo:hi + 1])
        sims, views = self.nodes.similarity_of_views(descriptor, candidates)
        m_raw = lo + int(np.argmax(sims))
        jump = c.filtering and m_raw - (self.m + min(int(self._pending), c.j_max)) > c.j_max
        if not jump:
            previous = self.m
            self.m = max(m_raw, self.m) if c.filtering else m_raw
            if self.m != previous:
                self._pending = max(self._pending - (self.m - previous), 0.0)
        sub = min(self.m + c.lookahead_nodes, self.goal_index)
        return TrackStep(m_raw, self.m, int(self.path[self.m]), int(views[self.m - lo]), sub, int(self.path[sub]),
                         float(sims[m_raw - lo]), bool(jump), self.m == self.goal_index)


# ----------------------------------------------------------------------------------- sequence matching


@dataclass(frozen=True)
class SequenceMatch:
    """Result of matching L keyframes against the whole map; ``node`` is where the last keyframe is."""

    node: int
    score: float
    runner_up_score: float
    accepted: bool
    keyframes: int

    @property
    def margin(self) -> float:
        return self.runner_up_score - self.score


class SequenceLocalizer:
    """Keyframe sequences matched against every node by min-sum dynamic programming on the map graph.

    Keyframe j may sit at any node within ``sequence_hops`` graph hops of keyframe j−1's node (staying
    put included), so the alignment follows edges in either direction and through junctions. Cost per
    keyframe: one N×D product plus a pass over the sparse neighbourhood, linear in the map size.
    """

    def __init__(self, topomap: TopoMap, nodes: NodeDescriptors, config: LocalizationConfig) -> None:
        if topomap.num_nodes < 2:
            raise ValueError("sequence localization needs a map of at least 2 nodes")
        self.nodes, self.config = nodes, config
        n = topomap.num_nodes
        e = topomap.edges
        adj = csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))
        self._adjacency = adj
        step = (adj + identity(n, format="csr")).astype(bool).astype(np.int32)
        reach = step.copy()
        for _ in range(config.sequence_hops - 1):
            reach = (reach @ step).astype(bool).astype(np.int32)
        self._reach = reach.tocsr()
        self._reach.sort_indices()
        excl = identity(n, format="csr", dtype=np.int32)
        for _ in range(config.sequence_exclusion_hops):
            excl = (excl @ step).astype(bool).astype(np.int32)
        self._exclusion = excl.tocsr()

    def nodes_within(self, node: int, hops: int) -> np.ndarray:
        """Boolean mask of the nodes at most ``hops`` graph steps from ``node``."""
        dist = dijkstra(self._adjacency, directed=False, indices=int(node), unweighted=True, limit=hops + 0.5)
        return np.isfinite(dist)

    def match(self, keyframes: np.ndarray, allowed: np.ndarray | None = None) -> SequenceMatch:
        """Match (L, D) keyframe descriptors, oldest first; ``allowed`` restricts the end node (a mask)."""
        q = np.atleast_2d(np.asarray(keyframes, dtype=np.float32))
        if len(q) == 0:
            raise ValueError("no keyframes to match")
        dist = np.sqrt(np.maximum(2.0 - 2.0 * self.nodes.similarity(q), 0.0))  # (L, N)
        mu, sigma = dist.mean(axis=1, keepdims=True), dist.std(axis=1, keepdims=True)
        z = (dist - mu) / np.maximum(sigma, 1e-6)
        indptr, indices = self._reach.indptr, self._reach.indices
        acc = z[0].copy()
        for j in range(1, len(z)):
            acc = z[j] + np.minimum.reduceat(acc[indices], indptr[:-1])
        score = acc / len(z)
        if allowed is not None:
            score = np.where(allowed, score, np.inf)
        best = int(np.argmin(score))
        near = np.zeros(len(score), dtype=bool)
        near[self._exclusion[best].indices] = True
        elsewhere = score[~near]
        runner_up = float(elsewhere.min()) if elsewhere.size else float("inf")
        accepted = runner_up - float(score[best]) >= self.config.sequence_margin
        return SequenceMatch(best, float(score[best]), runner_up, bool(accepted), len(z))


# ------------------------------------------------------------------------------------------- recovery


@dataclass(frozen=True)
class RecoveryStep:
    """What the recovery machine wants this cycle: a command to execute (None: none of its own), and
    the node it relocalized to (set once, when relocalization succeeds)."""

    phase: Phase
    command: Command | None
    relocalized_node: int | None = None
    match: SequenceMatch | None = None


class Recovery:
    """Backtrack, relocalize by sequence matching, hand back the node to replan from; or give up.

    While TRACKING, every executed command is recorded in a buffer of ``backtrack_steps``. ``start()``
    switches to BACKTRACKING: each cycle replays the newest buffered command negated, and the view is
    kept as a keyframe whenever the replayed motion has covered ``keyframe_spacing_m``. When the buffer is
    empty, RELOCALIZING matches the keyframes against the whole map; an ambiguous match creeps forward
    slowly collecting more keyframes (up to ``max_sequence_keyframes``; the agent checks that the way ahead is
free and calls :meth:`abandon` otherwise). When the search is restricted to the neighbourhood of the last
trusted match, the best end node of a full sequence is kept even without the margin. Success returns to
TRACKING with
    the recovered node; a try that ends ambiguous counts against ``max_recovery_tries``, after which the
    phase is FAILED and the agent stops.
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
        self._prior: np.ndarray | None = None

    def record(self, command: Command) -> None:
        """Remember a command executed while tracking."""
        if self.phase is Phase.TRACKING and self.config.backtrack_steps > 0:
            self._buffer.append(command)

    def start(self, last_node: int | None = None) -> None:
        """A jump was detected: begin a recovery try (or fail when the tries are used up). ``last_node`` is
        the last trusted match; relocalization then searches within ``recovery_radius_hops`` of it."""
        if last_node is not None:
            self._prior = self.localizer.nodes_within(last_node, self.config.recovery_radius_hops)
        if self.tries >= self.config.max_recovery_tries:
            self.phase = Phase.FAILED
            return
        self.tries += 1
        self.phase = Phase.BACKTRACKING
        self._keyframes, self._travel, self._target = [], 0.0, self.config.sequence_keyframes

    def abandon(self) -> RecoveryStep:
        """The current try cannot go on (the way ahead is blocked): begin the next try, or fail."""
        self.phase = Phase.TRACKING
        self.start()
        return RecoveryStep(self.phase, Command.stop())

    def step(self, descriptor: np.ndarray) -> RecoveryStep:
        """Advance the machine with the current view's descriptor."""
        if self.phase in (Phase.TRACKING, Phase.FAILED):
            return RecoveryStep(self.phase, Command.stop() if self.phase is Phase.FAILED else None)
        if not self._keyframes or self._travel >= self.spacing:
            self._keyframes.append(np.asarray(descriptor, dtype=np.float32))
            self._travel = 0.0
        if self.phase is Phase.BACKTRACKING:
            if self._buffer:
                cmd = self._buffer.pop()
                self._travel += abs(cmd.v_mps) * self.dt
                return RecoveryStep(self.phase, Command(-cmd.v_mps, -cmd.omega_radps))
            self.phase = Phase.RELOCALIZING
        if len(self._keyframes) >= min(self._target, self.config.max_sequence_keyframes):
            match = self.localizer.match(np.stack(self._keyframes), self._prior)
            settled = self._prior is not None and len(self._keyframes) >= self.config.max_sequence_keyframes
            if match.accepted or settled:  # near the last trusted match, the best of a full sequence is kept
                self.phase = Phase.TRACKING
                self.tries = 0  # the tries count within one recovery
                self._buffer.clear()
                return RecoveryStep(self.phase, Command.stop(), match.node, match)
            if len(self._keyframes) >= self.config.max_sequence_keyframes:
                # this try ended ambiguous: begin the next one, or fail when the tries are used up
                self.phase = Phase.TRACKING
                self.start()
                return RecoveryStep(self.phase, Command.stop(), None, match)
            self._target = min(2 * self._target, self.config.max_sequence_keyframes)
        self._travel += abs(self.creep.v_mps) * self.dt
        return RecoveryStep(self.phase, self.creep)
