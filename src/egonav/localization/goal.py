"""Goals given as images: the map node a photograph shows, found by place recognition over the whole map.

Every node scores by the cosine similarity of its best view to the goal image's descriptor. The best
node is the goal; the nodes within ``exclusion_m`` of it (metres, map positions) show the same place from
a step away and are not competitors. The goal is *ambiguous* when the best node elsewhere in the map is
nearly as close in descriptor space: the ratio of their matching distances sqrt(2 − 2·similarity) (the
ratio test of descriptor matching) exceeds ``max_distance_ratio``. ``confidence`` is 1 − that ratio: 1 for
an image of the map itself, 0 when another place matches as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.topomap import TopoMap
from egonav.vpr.base import DescriptorBackend
from egonav.vpr.matching import NodeDescriptors

__all__ = ["DEFAULT_EXCLUSION_M", "DEFAULT_MAX_DISTANCE_RATIO", "AmbiguousGoalError", "GoalMatch", "find_goal_node"]

DEFAULT_EXCLUSION_M = 1.0  # four node spacings: the same place seen from a step away
DEFAULT_MAX_DISTANCE_RATIO = 0.9  # our choice: another place within 10 % of the best distance is a tie


@dataclass(frozen=True)
class GoalMatch:
    """The goal node of an image and how sure the match is.

    Attributes:
        node: the goal node; view: its best-matching view; similarity: that view's cosine similarity.
        confidence: 1 − (best distance / best distance of a node farther than the exclusion radius), in [0, 1].
        candidates: (node, similarity) of the best distinct places, best first (each farther than the
            exclusion radius from those before it).
    """

    node: int
    view: int
    similarity: float
    confidence: float
    candidates: tuple[tuple[int, float], ...]


class AmbiguousGoalError(ValueError):
    """The goal image matches more than one place of the map about equally; ``candidates`` names them."""

    def __init__(self, message: str, candidates: tuple[tuple[int, float], ...]) -> None:
        super().__init__(message)
        self.candidates = candidates


def _distance(similarity: float) -> float:
    return math.sqrt(max(2.0 - 2.0 * similarity, 0.0))


def find_goal_node(topomap: TopoMap, image: np.ndarray, descriptor: DescriptorBackend, *,
                   exclusion_m: float = DEFAULT_EXCLUSION_M, max_distance_ratio: float = DEFAULT_MAX_DISTANCE_RATIO,
                   top: int = 5) -> GoalMatch:
    """The node of ``topomap`` that ``image`` (H×W×3 uint8) shows, by ``descriptor`` (the map must hold its
    descriptors: ``egonav map describe``).

    Raises:
        AmbiguousGoalError: another place matches within the distance ratio; the message names the
            candidates with their similarities.
        DescriptorMismatchError: the map has no descriptors of this backend.
        ValueError: the image is not an H×W×3 uint8 array.
    """
    if not 0.0 < max_distance_ratio <= 1.0:
        raise ValueError(f"max_distance_ratio must be in (0, 1], got {max_distance_ratio}")
    nodes = NodeDescriptors.for_backend(topomap, descriptor)
    query = descriptor.describe([image])[0]
    similarity = nodes.similarity(query)
    xy = topomap.poses[:, :2]
    candidates: list[tuple[int, float]] = []
    remaining = np.ones(topomap.num_nodes, dtype=bool)
    while remaining.any() and len(candidates) < max(top, 2):
        node = int(np.flatnonzero(remaining)[np.argmax(similarity[remaining])])
        candidates.append((node, float(similarity[node])))
        remaining &= np.linalg.norm(xy - xy[node], axis=1) > exclusion_m
    best, best_similarity = candidates[0]
    views = np.asarray(nodes.views_of([best])[0])
    view = int(views[np.argmax(nodes.view_similarity(query, views))])
    listed = tuple(candidates[:top])
    if len(candidates) < 2:  # the whole map lies within the exclusion radius: one place
        return GoalMatch(best, view, best_similarity, 1.0, listed)
    ratio = _distance(best_similarity) / max(_distance(candidates[1][1]), 1e-12)
    if ratio > max_distance_ratio:
        named = ", ".join(f"node {n} (similarity {s:.3f})" for n, s in listed)
        raise AmbiguousGoalError(
            f"the goal image matches several places of the map about equally (distance ratio {ratio:.2f} > "
            f"{max_distance_ratio:g}): {named}; give the goal as a node, or an image of a more distinctive view",
            listed)
    return GoalMatch(best, view, best_similarity, float(1.0 - ratio), listed)
