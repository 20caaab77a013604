"""Geometry-informed waypoint refinement (paper section III-C, equations 2–5).

Given the predicted waypoint ŵ (base frame), a segmentation and its bird's-eye grid, and the stored
poses of the matched and the subgoal node:

1. cross-modal check: if more than γ of the traversable pixels are nearer than d_safe, keep ŵ;
2. candidates: the skeleton of the traversable cells (iterative thinning), sampled every 0.25 m of
   skeleton length from the point nearest the robot, plus ŵ itself;
3. energy E = λs E_safe + λc E_coher + λp E_prior with
   E_safe = σ(d_safe − d(w); k), d(w) the confidence-weighted mean clearance over a window around w,
   E_coher = ½ (1 − cos∠(v_w, v_g)), v_w the vector from the matched node to the candidate (the
   candidate placed in the world by the matched node's pose), v_g from the matched node to the subgoal node,
   E_prior = σ(‖w − ŵ‖ − d_prior; k), σ(x; k) = 1 / (1 + e^(−k x));
4. w* = argmin E (ties keep ŵ); δ = ‖w* − ŵ‖; clearance d(w*).

Whenever refinement cannot run (check failed, no floor, empty skeleton, ŵ outside the grid, bad
input) ŵ is returned unchanged with the reason; nothing here raises in the control loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from skimage.morphology import skeletonize

from egonav.geometry import Pose2D
from egonav.params import StageConfig, param
from egonav.perception.base import Segmentation
from egonav.perception.birdseye import BirdsEyeGrid

__all__ = [
    "RefinementConfig",
    "RefinementResult",
    "coherence_energy",
    "consistency_check",
    "logistic",
    "prior_energy",
    "refine_waypoint",
    "safety_energy",
    "skeleton_candidates",
    "weighted_clearance",
]


@dataclass(frozen=True)
class RefinementConfig(StageConfig):
    """Parameters of the candidate sampling, the consistency check and the energy E (paper eq. 2-5)."""

    enabled: bool = param(True, doc="refine the predicted waypoint (off: use it as predicted)", source="DESIGN.md presets")
    d_safe_m: float = param(
        0.8, doc="clearance threshold d_safe of E_safe, the consistency check and g_c", unit="m",
        source="paper Table III", lo=0.0, lo_open=True, hi=5.0,
    )
    d_prior_factor: float = param(
        2.0, doc="d_prior = d_prior_factor * d_safe (E_prior's tolerance)", source="paper Table III (d_prior = 2 d_safe)",
        lo=0.0, lo_open=True, hi=10.0,
    )
    lambda_safe: float = param(0.5, doc="weight of E_safe", source="paper Table III", lo=0.0, hi=100.0)
    lambda_coher: float = param(1.5, doc="weight of E_coher", source="paper Table III", lo=0.0, hi=100.0)
    lambda_prior: float = param(1.0, doc="weight of E_prior", source="paper Table III", lo=0.0, hi=100.0)
    steepness_k: float = param(3.0, doc="steepness k of the logistic sigma(x; k)", unit="1/m", source="paper Table III",
                               lo=0.0, lo_open=True, hi=100.0)
    consistency_gamma: float = param(
        0.2, doc="skip refinement when more than this fraction of traversable pixels is nearer than d_safe",
        source="paper Table III", lo=0.0, hi=1.0,
    )
    candidate_spacing_m: float = param(0.25, doc="spacing of candidates along the skeleton", unit="m",
                                       source="paper section III-C", lo=0.01, hi=5.0)
    clearance_window_m: float = param(
        0.15, doc="half-width of the window over which d(w) is confidence-averaged", unit="m",
        source="our choice (paper: 'a local window'; three 5 cm cells each side)", lo=0.0, hi=1.0,
    )
    use_safe: bool = param(True, doc="include E_safe (off for the egonav-no-safe ablation)", source="paper Table V")
    use_coher: bool = param(True, doc="include E_coher (off for the egonav-no-coher ablation)", source="paper Table V")
    use_prior: bool = param(True, doc="include E_prior (off for the egonav-no-prior ablation)", source="paper Table V")

    @property
    def d_prior_m(self) -> float:
        """d_prior in metres (1.6 m at the defaults)."""
        return self.d_prior_factor * self.d_safe_m


def logistic(x: np.ndarray | float, k: float) -> np.ndarray:
    """σ(x; k) = 1 / (1 + e^(−k x))."""
    return 1.0 / (1.0 + np.exp(-k * np.asarray(x, dtype=float)))


def safety_energy(clearance_m: np.ndarray, config: RefinementConfig) -> np.ndarray:
    """Equation 3: E_safe = σ(d_safe − d(w); k); 0.5 at d(w) = d_safe."""
    return logistic(config.d_safe_m - np.asarray(clearance_m, dtype=float), config.steepness_k)


def coherence_energy(candidates: np.ndarray, guidance: np.ndarray) -> np.ndarray:
    """Equation 4: E_coher = ½ (1 − cos) between each candidate vector and the guidance vector.

    Both are in the matched node's frame (the candidate placed by the matched node's pose, minus that
    pose's position, is the candidate's own base-frame vector). A candidate at the origin, or a zero
    guidance vector (subgoal = matched node), has no direction: its energy is ½ (neutral).
    """
    w = np.asarray(candidates, dtype=float).reshape(-1, 2)
    g = np.asarray(guidance, dtype=float).reshape(2)
    norms = np.linalg.norm(w, axis=1) * np.linalg.norm(g)
    cos = np.divide(w @ g, norms, out=np.zeros(len(w)), where=norms > 1e-9)
    return 0.5 * (1.0 - np.clip(cos, -1.0, 1.0))


def prior_energy(candidates: np.ndarray, predicted: np.ndarray, config: RefinementConfig) -> np.ndarray:
    """Equation 5: E_prior = σ(‖w − ŵ‖ − d_prior; k) (σ(−k d_prior) ≈ 0.008 for ŵ itself)."""
    d = np.linalg.norm(np.asarray(candidates, dtype=float).reshape(-1, 2) - np.asarray(predicted)[:2], axis=1)
    return logistic(d - config.d_prior_m, config.steepness_k)


def consistency_check(segmentation: Segmentation, depth: np.ndarray, config: RefinementConfig) -> tuple[bool, float]:
    """(passes, fraction): the fraction of traversable pixels with depth below d_safe must not exceed γ."""
    trav = segmentation.traversable
    count = int(trav.sum())
    if count == 0:
        return False, 0.0
    near = np.sum(trav & (np.nan_to_num(depth, nan=np.inf) < config.d_safe_m))
    fraction = float(near) / count
    return fraction <= config.consistency_gamma, fraction


def weighted_clearance(grid: BirdsEyeGrid, points_xy: np.ndarray, window_m: float) -> np.ndarray:
    """d(w): the mean clearance over a square window around each point, each cell weighted by its
    traversability confidence; where all weights are 0 (an obstacle or unseen cell) the cell's own
    clearance. Points outside the grid get NaN. Window sums come from summed-area tables of the grid."""
    spec = grid.spec
    ij = spec.cell_of(np.asarray(points_xy, dtype=float).reshape(-1, 2))
    inside = spec.contains(ij)
    i, j = ij[inside, 0], ij[inside, 1]
    r = int(round(window_m / spec.resolution_m))
    weights = grid.confidence.astype(np.float64) * grid.traversable
    # one summed-area table of three layers: Σ weight, Σ weight × clearance, and the count of weighted cells
    # (integers, exact in float64: "no weight at all" is decided exactly, not from a rounded float sum)
    layers = np.stack([weights, weights * grid.clearance_m, weights > 0])
    table = np.zeros((3, spec.rows + 1, spec.cols + 1))
    np.cumsum(np.cumsum(layers, axis=1), axis=2, out=table[:, 1:, 1:])
    r0, r1 = np.clip(i - r, 0, spec.rows), np.clip(i + r + 1, 0, spec.rows)
    c0, c1 = np.clip(j - r, 0, spec.cols), np.clip(j + r + 1, 0, spec.cols)
    total, weighted, count = table[:, r1, c1] - table[:, r0, c1] - table[:, r1, c0] + table[:, r0, c0]
    out = np.full(len(ij), np.nan)
    some = count > 0.5
    out[inside] = np.where(some, weighted / np.where(some, total, 1.0), grid.clearance_m[i, j])
    return out


def skeleton_candidates(grid: BirdsEyeGrid, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(candidates (K, 2) metric points, skeleton mask): skeleton pixels where the skeleton length from
    the pixel nearest the robot crosses a multiple of ``spacing_m`` (each component from its own start)."""
    skeleton = skeletonize(grid.traversable)
    cells = np.argwhere(skeleton)
    if len(cells) == 0:
        return np.zeros((0, 2)), skeleton
    index = -np.ones(grid.spec.shape, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    rows, cols, weights = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ni, nj = cells[:, 0] + di, cells[:, 1] + dj
        ok = (ni >= 0) & (ni < grid.spec.rows) & (nj >= 0) & (nj < grid.spec.cols)
        nb = np.full(len(cells), -1)
        nb[ok] = index[ni[ok], nj[ok]]
        has = nb >= 0
        rows.append(np.flatnonzero(has))
        cols.append(nb[has])
        weights.append(np.full(has.sum(), math.hypot(di, dj) * grid.spec.resolution_m))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    graph = coo_matrix((w, (r, c)), shape=(len(cells),) * 2).tocsr()
    _, component = connected_components(graph, directed=False)
    xy = grid.spec.centre_of(cells)
    dist_to_robot = np.linalg.norm(xy, axis=1)
    starts = [int(np.flatnonzero(component == k)[np.argmin(dist_to_robot[component == k])])
              for k in range(component.max() + 1)]
    along = dijkstra(graph, directed=False, indices=starts, min_only=True)
    bucket = np.floor(along / spacing_m)
    # a pixel is a candidate when an edge into it crosses a spacing multiple (or it starts a component)
    crossing = np.zeros(len(cells), dtype=bool)
    crossing[starts] = True
    both = np.concatenate([r, c]), np.concatenate([c, r])
    farther = along[both[1]] > along[both[0]]
    crossing[both[1][farther & (bucket[both[1]] > bucket[both[0]])]] = True
    return xy[crossing], skeleton


@dataclass(frozen=True, eq=False)
class RefinementResult:
    """The refined waypoint and everything behind it.

    w_star: (x, y, θ) in the base frame; delta_m = ‖w* − ŵ‖; clearance_m = d(w*) (NaN if unknown);
    kept_prediction: w* is ŵ; reason: why refinement did not run (None when it did);
    candidates: (K, 2), row 0 is ŵ; energies: (K, 3) E_safe, E_coher, E_prior (0 for a switched-off term);
    total: (K,) E; skeleton: the skeleton mask (or None).
    """

    w_star: np.ndarray
    delta_m: float
    clearance_m: float
    kept_prediction: bool
    reason: str | None
    candidates: np.ndarray
    energies: np.ndarray
    total: np.ndarray
    skeleton: np.ndarray | None
    consistency_fraction: float


def _unrefined(predicted: np.ndarray, reason: str, clearance: float = float("nan"), fraction: float = float("nan"),
               skeleton: np.ndarray | None = None) -> RefinementResult:
    wp = np.asarray(predicted, dtype=float)
    return RefinementResult(wp.copy(), 0.0, clearance, True, reason, wp[None, :2].copy(), np.zeros((1, 3)),
                            np.zeros(1), skeleton, fraction)


def refine_waypoint(predicted: np.ndarray, segmentation: Segmentation, depth: np.ndarray, grid: BirdsEyeGrid,
                    matched_pose: Pose2D, subgoal_pose: Pose2D, config: RefinementConfig) -> RefinementResult:
    """Refine ŵ = (x, y, Δθ) (base frame, m, rad); see the module docstring. Never raises on bad data."""
    wp = np.asarray(predicted, dtype=float).ravel()
    if wp.size != 3 or not np.isfinite(wp).all():
        return _unrefined(np.nan_to_num(wp[:3] if wp.size >= 3 else np.zeros(3)), "predicted waypoint is not finite")
    if not config.enabled:
        return _unrefined(wp, "refinement disabled")
    passes, fraction = consistency_check(segmentation, depth, config)
    if not segmentation.traversable.any():
        return _unrefined(wp, "no traversable pixels (no floor in view or no valid depth)", fraction=fraction)
    if not passes:
        return _unrefined(wp, f"consistency check failed: {fraction:.0%} of traversable pixels are nearer than "
                              f"d_safe (γ = {config.consistency_gamma:.0%})", fraction=fraction)
    if not grid.spec.contains(grid.spec.cell_of(wp[:2])):
        return _unrefined(wp, "predicted waypoint is outside the bird's-eye grid", fraction=fraction)
    sampled, skeleton = skeleton_candidates(grid, config.candidate_spacing_m)
    if len(sampled) == 0:
        return _unrefined(wp, "empty skeleton (no traversable region in the grid)",
                          float(weighted_clearance(grid, wp[:2], config.clearance_window_m)[0]), fraction, skeleton)
    candidates = np.vstack([wp[None, :2], sampled])
    clearance = weighted_clearance(grid, candidates, config.clearance_window_m)
    guidance = (matched_pose.inverse() @ subgoal_pose)
    energies = np.zeros((len(candidates), 3))
    if config.use_safe:
        energies[:, 0] = safety_energy(clearance, config)
    if config.use_coher:
        energies[:, 1] = coherence_energy(candidates, np.array([guidance.x, guidance.y]))
    if config.use_prior:
        energies[:, 2] = prior_energy(candidates, wp, config)
    total = energies @ np.array([config.lambda_safe, config.lambda_coher, config.lambda_prior])
    best = int(np.argmin(total))  # argmin returns the first minimum: ties keep ŵ (row 0)
    if best == 0:
        w_star = wp.copy()
    else:
        x, y = candidates[best]
        w_star = np.array([x, y, math.atan2(y, x)])
    return RefinementResult(w_star, float(np.linalg.norm(w_star[:2] - wp[:2])), float(clearance[best]), best == 0,
                            None, candidates, energies, total, skeleton, fraction)
