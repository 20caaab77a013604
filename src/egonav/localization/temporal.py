"""The official GNM / ViNT / NoMaD navigate loop's localization: the predictor's temporal distance (``temporal-distance``).

Each cycle the waypoint predictor estimates its temporal distance from the current observation to the view of
every node of Γ within ``temporal_radius_nodes`` of the last closest node (the official ``--radius``, 4); the
closest node is the one of least distance, and the subgoal is that node, or the next one along Γ when the
distance is below ``close_threshold`` (the official ``--close-threshold``, 3). The goal is reached when the
closest node is the goal. No VPR, no clamp, no jump test (the official loop has none): the agent's descriptor
is not used. The predictor's distances come through :attr:`TemporalDistanceTracker.distances`, which the
agent sets (``needs_distances``); a predictor without a distance head cannot drive it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from egonav.localization.base import STILL, LocalizationConfig, Motion, TrackStep, checked_path
from egonav.topomap import TopoMap
from egonav.vpr.matching import NodeDescriptors

__all__ = ["TemporalDistanceTracker"]


class TemporalDistanceTracker:
    """The closest node of Γ by the predictor's temporal distance, within a radius of the last one."""

    estimates_pose = False
    needs_distances = True

    def __init__(self, path: np.ndarray, nodes: NodeDescriptors, config: LocalizationConfig, start_index: int = 0, *,
                 path_views: list[np.ndarray] | None = None, topomap: TopoMap | None = None) -> None:
        self.path, self.config = checked_path(path, start_index), config
        self.views = [int(v[0]) for v in path_views] if path_views is not None else \
            [int(nodes.views_of([n])[0][0]) for n in self.path]
        self.m = int(start_index)
        self.distances: Callable[[list[int]], np.ndarray] | None = None  # set by the agent

    @property
    def goal_index(self) -> int:
        return len(self.path) - 1

    def step(self, descriptor: np.ndarray, motion: Motion = STILL,
             compass: Callable[[int], float] | None = None) -> TrackStep:
        """One cycle of the official loop (the descriptor, motion and compass are not used)."""
        if self.distances is None:
            raise RuntimeError("the temporal-distance tracker needs the predictor's distances (set by the agent)")
        c = self.config
        lo = max(self.m - c.temporal_radius_nodes, 0)
        hi = min(self.m + c.temporal_radius_nodes + 1, self.goal_index)  # the official loop's end, inclusive
        dist = np.asarray(self.distances(self.views[lo:hi + 1]), dtype=float).ravel()
        if len(dist) != hi - lo + 1 or not np.isfinite(dist).all():
            raise ValueError(f"the predictor gave {len(dist)} distances for {hi - lo + 1} nodes, or non-finite ones")
        best = int(np.argmin(dist))
        self.m = lo + best
        sub = lo + min(best + int(dist[best] < c.close_threshold), hi - lo)
        return TrackStep(self.m, self.m, int(self.path[self.m]), self.views[self.m], sub, int(self.path[sub]),
                         -float(dist[best]), False, self.m == self.goal_index)
