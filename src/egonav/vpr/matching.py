"""Descriptor matching against a map: per-node similarity (a node scores by its best view).

Queries meet views by cosine similarity unless the backend has its own ``similarity(queries, refs)``
(``(L, D)`` and ``(V, D)`` unit descriptors → ``(L, V)``): HOG compares its cell grids over small
horizontal offsets (:func:`egonav.vpr.classical.shifted_grid_similarity`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from egonav.topomap import DescriptorSet, TopoMap
from egonav.vpr.base import DescriptorBackend, DescriptorMismatchError

__all__ = ["NodeDescriptors", "Similarity", "cosine_similarity", "describe_map"]

Similarity = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``(queries (L, D), refs (V, D)) → (L, V)`` similarity of unit descriptors (higher is more alike, 1 at most)."""


def cosine_similarity(queries: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """(L, V) dot products of (L, D) queries with (V, D) references: the cosine of unit descriptors."""
    return queries @ refs.T


def describe_map(topomap: TopoMap, backend: DescriptorBackend, batch: int = 64) -> DescriptorSet:
    """Descriptors of every view of a map, in view order."""
    rows = [backend.describe([v.rgb for v in topomap.views[i:i + batch]]) for i in range(0, len(topomap.views), batch)]
    return DescriptorSet(backend.name, np.concatenate(rows).astype(np.float32))


def _registry_name(backend_name: str) -> str:
    """The registry name a backend's ``name`` starts with ('hog-80x60-c10-rg10' → 'hog', 'vpr-sim-256' → 'vpr-sim')."""
    from egonav.vpr import DESCRIPTORS

    known = [n for n in DESCRIPTORS.names() if backend_name.startswith(n)]
    return max(known, key=len) if known else backend_name


class NodeDescriptors:
    """A map's view descriptors arranged for fast node matching.

    ``similarity(q)`` is the similarity of a query to every node (``compare``, cosine by default), a node
    taking the best of its views; ``distance(q)`` is the matching distance sqrt(2 − 2·similarity) of unit
    vectors. :meth:`for_backend` takes the name, size and similarity from a descriptor backend.
    """

    def __init__(self, topomap: TopoMap, backend_name: str, dim: int, compare: Similarity = cosine_similarity) -> None:
        d = topomap.descriptors
        if d is None:
            raise DescriptorMismatchError(
                f"the map has no descriptors; run `egonav map describe MAPDIR --backend {_registry_name(backend_name)}`")
        if d.backend != backend_name or d.dim != dim:
            raise DescriptorMismatchError(
                f"the map's descriptors come from backend '{d.backend}' ({d.dim}-d), but the localizer uses "
                f"'{backend_name}' ({dim}-d); describe the map again with the same backend")
        self.num_nodes = topomap.num_nodes
        self.dim = dim
        self.compare = compare
        order = np.argsort(topomap.view_node, kind="stable")
        self.view_order = order
        self.by_view = d.vectors
        self.vectors = d.vectors[order]
        self.view_node = topomap.view_node[order]
        self._starts = np.flatnonzero(np.r_[True, np.diff(self.view_node) != 0])

    @classmethod
    def for_backend(cls, topomap: TopoMap, backend: DescriptorBackend) -> NodeDescriptors:
        """The map's descriptors matched the way ``backend`` compares them (its ``similarity`` where it has one)."""
        return cls(topomap, backend.name, backend.dim, getattr(backend, "similarity", cosine_similarity))

    def _check(self, query: np.ndarray) -> np.ndarray:
        q = np.asarray(query, dtype=np.float32)
        if q.shape[-1] != self.dim:
            raise DescriptorMismatchError(f"query descriptor has {q.shape[-1]} dimensions, the map's have {self.dim}")
        if not np.isfinite(q).all():
            raise ValueError("query descriptor contains NaN or infinite values")
        return q

    def similarity(self, query: np.ndarray) -> np.ndarray:
        """(N,) best-view similarity (``compare``) for one (D,) query, or (L, N) for (L, D) queries."""
        q = self._check(query)
        views = self.compare(np.atleast_2d(q), self.vectors)  # (L, V)
        sims = np.maximum.reduceat(views, self._starts, axis=-1)
        return sims[0] if q.ndim == 1 else sims

    def views_of(self, nodes: np.ndarray) -> list[np.ndarray]:
        """For each node, the indices (into the map's views) of all its views."""
        ends = np.r_[self._starts[1:], len(self.view_node)]
        return [self.view_order[self._starts[n]:ends[n]] for n in np.asarray(nodes)]

    def view_similarity(self, query: np.ndarray, views: np.ndarray) -> np.ndarray:
        """Similarity (``compare``) of one (D,) query to each of the given views (indices into the map's views)."""
        return self.compare(self._check(query)[None], self.by_view[np.asarray(views, dtype=np.int64)])[0]

    def similarity_of_views(self, query: np.ndarray, view_sets: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Best similarity of one query to each of a few nodes, a node scoring by the best of the given views
        (indices into the map's views), and the index of that view."""
        q = self._check(query)
        every = np.concatenate(view_sets).astype(np.int64)
        scores = self.compare(q[None], self.by_view[every])[0]
        sims = np.empty(len(view_sets), dtype=np.float32)
        best_views = np.empty(len(view_sets), dtype=np.int64)
        start = 0
        for k, views in enumerate(view_sets):
            best = start + int(np.argmax(scores[start:start + len(views)]))
            sims[k], best_views[k] = scores[best], every[best]
            start += len(views)
        return sims, best_views

    def distance(self, query: np.ndarray) -> np.ndarray:
        return np.sqrt(np.maximum(2.0 - 2.0 * self.similarity(query), 0.0))
