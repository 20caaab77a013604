"""The paper's tracker: VPR over a sliding window along Γ, the clamp and the jump test (``window``)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from egonav.localization.base import STILL, LocalizationConfig, Motion, TrackStep, checked_path
from egonav.topomap import TopoMap
from egonav.vpr.matching import NodeDescriptors

__all__ = ["PathTracker"]


class PathTracker:
    """Window matching along Γ with the paper's clamp and jump detection. With ``path_views`` a node is
    matched only by its views recorded facing along Γ (see :func:`~egonav.localization.views_along`)."""

    estimates_pose = False

    def __init__(self, path: np.ndarray, nodes: NodeDescriptors, config: LocalizationConfig, start_index: int = 0, *,
                 path_views: list[np.ndarray] | None = None, topomap: TopoMap | None = None) -> None:
        path = checked_path(path, start_index, nodes.num_nodes)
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

    def step(self, descriptor: np.ndarray, motion: Motion = STILL,
             compass: Callable[[int], float] | None = None) -> TrackStep:
        """Match one query descriptor and advance the index (the compass is not used).

        The jump test allows for the commanded motion accumulated since the index last moved
        (``motion.advance_nodes`` per cycle, at most j_max more nodes), so a match that lagged behind and
        catches up is not taken for a spurious jump.
        """
        c = self.config
        self._pending += max(motion.advance_nodes, 0.0)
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
