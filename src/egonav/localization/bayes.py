"""PlaceNav's topological Bayesian filter along Γ (``bayes``), with the arithmetic of its official code.

The belief b is a distribution over the N nodes of Γ in path order. With distances
d_n = sqrt(2 − 2·x_n·q) of the unit query q to the node descriptors x_n:

* **initialize(q)**: λ = ln δ / (Q_97.5(d) − Q_2.5(d)) from this first query's distances (numpy's linear
  quantiles), then b ∝ exp(−λ·d);
* **update(q)**: predict by summing b over the uniform transition window,
  b⁻(n) = Σ_{j = n − w_u + 1}^{n − w_l} b(j), the belief being extended beyond both ends by mirroring
  (b(−1) = b(0), b(−2) = b(1), …, b(N) = b(N − 1), …: the official code's symmetric padding); where
  w_l > 0 the first w_l nodes get no mass; then b ∝ b⁻ · exp(−λ·d) and the match is argmax b.

With the default window (w_l, w_u) = (−1, 2) a node takes the mass of itself and both neighbours, an end
node twice its own. PlaceNav's navigation loop initializes on its first frame and updates on that same
frame at once (the first observation counts twice); :class:`BayesTracker` does the same.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from egonav.localization.base import STILL, LocalizationConfig, Motion, TrackStep, checked_path
from egonav.topomap import TopoMap
from egonav.vpr.matching import NodeDescriptors

__all__ = ["BayesTracker", "TopologicalBayesFilter", "likelihood_rate"]


def likelihood_rate(distances: np.ndarray, delta: float) -> float:
    """λ = ln δ / (Q97.5 − Q2.5) of ``distances`` (numpy's linear quantiles): a 2.5th-percentile match is δ
    times as likely as a 97.5th-percentile one. Equal distances carry no information: λ = 0."""
    low, high = np.quantile(distances, [0.025, 0.975])
    return float(np.log(delta) / (high - low)) if high > low else 0.0


class TopologicalBayesFilter:
    """The filter over ``descriptors``: (N, D) unit rows, one per node of Γ in path order.

    ``initialize`` and ``update`` take a (D,) unit query; ``initialize_distances`` / ``update_distances``
    take the (N,) distances directly (a tracker whose nodes have several views gives each node its best).
    """

    def __init__(self, descriptors: np.ndarray, delta: float = 10.0, window_lower: int = -1,
                 window_upper: int = 2) -> None:
        x = np.asarray(descriptors, dtype=np.float64)
        if x.ndim != 2 or len(x) == 0:
            raise ValueError(f"descriptors must be a non-empty (N, D) array, got shape {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("descriptors contain NaN or infinite values")
        if not delta > 1.0:
            raise ValueError(f"delta must be > 1 (a likelihood ratio), got {delta}")
        if window_upper <= window_lower:
            raise ValueError(f"the transition window [{window_lower}, {window_upper}) is empty")
        self.descriptors, self.delta = x, float(delta)
        self.window_lower, self.window_upper = int(window_lower), int(window_upper)
        self.lam = 0.0
        self.belief: np.ndarray | None = None

    @property
    def num_nodes(self) -> int:
        return len(self.descriptors)

    def distances(self, query: np.ndarray) -> np.ndarray:
        """(N,) sqrt(2 − 2·x_n·q) of a (D,) unit query."""
        q = np.asarray(query, dtype=np.float64)
        if q.shape != (self.descriptors.shape[1],):
            raise ValueError(f"query must have shape ({self.descriptors.shape[1]},), got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError("query descriptor contains NaN or infinite values")
        return np.sqrt(np.maximum(2.0 - 2.0 * (self.descriptors @ q), 0.0))

    def initialize(self, query: np.ndarray) -> np.ndarray:
        """Calibrate λ on ``query`` and set b ∝ exp(−λ·d); returns the belief."""
        return self.initialize_distances(self.distances(query))

    def initialize_distances(self, distances: np.ndarray) -> np.ndarray:
        d = self._checked(distances)
        self.lam = likelihood_rate(d, self.delta)
        belief = np.exp(-self.lam * d)
        self.belief = belief / belief.sum()
        return self.belief.copy()

    def update(self, query: np.ndarray) -> tuple[int, np.ndarray]:
        """Predict with the transition window, weigh by ``query``; returns (argmax node index, belief)."""
        return self.update_distances(self.distances(query))

    def update_distances(self, distances: np.ndarray) -> tuple[int, np.ndarray]:
        if self.belief is None:
            raise RuntimeError("initialize(query) the filter before update(query)")
        d = self._checked(distances)
        posterior = self.predicted() * np.exp(-self.lam * d)
        self.belief = posterior / posterior.sum()
        return int(np.argmax(self.belief)), self.belief.copy()

    def predicted(self) -> np.ndarray:
        """b⁻: the belief summed over the transition window, mirrored at both ends (not normalized)."""
        b, lower, upper = self.belief, self.window_lower, self.window_upper
        width = upper - lower
        mirrored = np.pad(b, width - 1, mode="symmetric")
        # sums[i] = mirrored[i] + … + mirrored[i + width − 1]; the belief's node n sits at n + width − 1
        sums = np.convolve(mirrored, np.ones(width), mode="valid")
        out = np.empty_like(b)
        if lower < 0:
            out[:] = sums[-lower: len(b) - lower]
        else:
            out[lower:] = sums[: len(b) - lower]
            out[:lower] = 0.0
        return out

    def _checked(self, distances: np.ndarray) -> np.ndarray:
        d = np.asarray(distances, dtype=np.float64)
        if d.shape != (self.num_nodes,):
            raise ValueError(f"distances must have shape ({self.num_nodes},), got {d.shape}")
        return d


class BayesTracker:
    """The ``bayes`` tracker: :class:`TopologicalBayesFilter` over Γ, each node's distance from its best view
    facing along Γ; the match is the belief's argmax, the subgoal ``lookahead_nodes`` ahead, never a jump."""

    estimates_pose = False

    def __init__(self, path: np.ndarray, nodes: NodeDescriptors, config: LocalizationConfig, *,
                 path_views: list[np.ndarray] | None = None, topomap: TopoMap | None = None) -> None:
        path = checked_path(path)
        self.path, self.nodes, self.config = path, nodes, config
        self.path_views = path_views if path_views is not None else nodes.views_of(path)
        representative = nodes.by_view[[int(v[0]) for v in self.path_views]]
        self.filter = TopologicalBayesFilter(representative, config.bayes_delta, config.bayes_window_lower,
                                             config.bayes_window_upper)

    def step(self, descriptor: np.ndarray, motion: Motion = STILL,
             compass: Callable[[int], float] | None = None) -> TrackStep:
        """One filter update on the current view (motion and compass are not used, as in PlaceNav)."""
        sims, views = self.nodes.similarity_of_views(descriptor, self.path_views)
        distances = np.sqrt(np.maximum(2.0 - 2.0 * sims.astype(np.float64), 0.0))
        if self.filter.belief is None:
            self.filter.initialize_distances(distances)
        m, _ = self.filter.update_distances(distances)
        last = len(self.path) - 1
        sub = min(m + self.config.lookahead_nodes, last)
        raw = int(np.argmin(distances))
        return TrackStep(raw, m, int(self.path[m]), int(views[m]), sub, int(self.path[sub]), float(sims[m]), False,
                         m == last)
