"""The topological map: nodes with poses and views, edges, shortest paths (paper section III-A)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from egonav.geometry import PinholeCamera

__all__ = ["DescriptorSet", "MapView", "NodeNotInMapError", "TopoMap", "UnreachableGoalError"]


class NodeNotInMapError(KeyError):
    """A node index that the map does not have."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0])


class UnreachableGoalError(ValueError):
    """No path joins the two nodes: they lie in different connected components."""


@dataclass(frozen=True, eq=False)
class MapView:
    """One recorded image of a node.

    Attributes:
        rgb: H×W×3 uint8 image.
        depth: H×W float32 planar depth in metres (NaN invalid), or None.
        sequence: index of the recorded sequence it came from.
        frame: index of the frame within that sequence.
        timestamp_s: recording time in seconds.
        yaw: the recorded heading of this view (rad, world frame); a merged view keeps its own.
    """

    rgb: np.ndarray
    depth: np.ndarray | None
    sequence: int
    frame: int
    timestamp_s: float
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise ValueError(f"view rgb must be H×W×3 uint8, got shape {self.rgb.shape} dtype {self.rgb.dtype}")
        if self.depth is not None and self.depth.shape != self.rgb.shape[:2]:
            raise ValueError(f"view depth has shape {self.depth.shape}, rgb is {self.rgb.shape[:2]}")


@dataclass(frozen=True, eq=False)
class DescriptorSet:
    """One descriptor per view (rows in view order), with the backend that made them."""

    backend: str
    vectors: np.ndarray

    def __post_init__(self) -> None:
        if self.vectors.ndim != 2 or self.vectors.dtype != np.float32:
            raise ValueError(f"descriptors must be a 2-D float32 array, got {self.vectors.shape} {self.vectors.dtype}")
        if not np.isfinite(self.vectors).all():
            raise ValueError("descriptors contain NaN or infinite values")

    @property
    def dim(self) -> int:
        return int(self.vectors.shape[1])


@dataclass(frozen=True, eq=False)
class TopoMap:
    """Nodes (pose + views) joined by undirected edges between temporally adjacent nodes.

    Attributes:
        poses: (N, 3) float64 world poses (x, y, yaw) of the nodes (m, rad).
        views: all views; ``view_node[v]`` is the node that view ``v`` belongs to.
        view_node: (V,) int64.
        edges: (E, 2) int64 node index pairs, each unordered pair once, no self-loops.
        descriptors: one row per view, or None before ``egonav map describe``.
        camera: the intrinsics of the recording camera where the recording gave them (a bag's
            ``CameraInfo``), else None.
    """

    poses: np.ndarray
    views: tuple[MapView, ...]
    view_node: np.ndarray
    edges: np.ndarray
    descriptors: DescriptorSet | None = None
    camera: PinholeCamera | None = None
    _adjacency: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.num_nodes
        if self.poses.ndim != 2 or self.poses.shape[1] != 3 or not np.isfinite(self.poses).all():
            raise ValueError(f"poses must be a finite (N, 3) array, got shape {self.poses.shape}")
        if self.view_node.shape != (len(self.views),):
            raise ValueError(f"view_node has shape {self.view_node.shape}, expected ({len(self.views)},)")
        if len(self.views) and (self.view_node.min() < 0 or self.view_node.max() >= n):
            raise ValueError("a view belongs to a node that does not exist")
        if n and np.bincount(self.view_node, minlength=n).min() == 0:
            missing = np.flatnonzero(np.bincount(self.view_node, minlength=n) == 0)
            raise ValueError(f"nodes without any view: {missing[:10].tolist()}")
        if self.edges.ndim != 2 or self.edges.shape[1] != 2:
            raise ValueError(f"edges must have shape (E, 2), got {self.edges.shape}")
        if len(self.edges) and (self.edges.min() < 0 or self.edges.max() >= n):
            raise ValueError(f"an edge joins a node outside 0..{n - 1}")
        if np.any(self.edges[:, 0] == self.edges[:, 1]):
            raise ValueError("an edge joins a node to itself")
        if self.camera is not None and len(self.views):
            h, w = self.views[0].rgb.shape[:2]
            if (self.camera.height, self.camera.width) != (h, w):
                raise ValueError(f"camera is {self.camera.width}×{self.camera.height}, the views are {w}×{h}")
        if self.descriptors is not None and self.descriptors.vectors.shape[0] != len(self.views):
            raise ValueError(
                f"{self.descriptors.vectors.shape[0]} descriptors for {len(self.views)} views"
            )

    @property
    def num_nodes(self) -> int:
        return int(self.poses.shape[0])

    @property
    def num_edges(self) -> int:
        return int(self.edges.shape[0])

    def views_of(self, node: int) -> list[int]:
        """View indices of a node."""
        self._check_node(node)
        return np.flatnonzero(self.view_node == node).tolist()

    def view_facing(self, node: int, bearing_rad: float) -> int:
        """The view of ``node`` whose recorded heading is closest to ``bearing_rad`` (world frame)."""
        views = self.views_of(node)
        yaws = np.array([self.views[v].yaw for v in views])
        return views[int(np.argmin(np.abs((yaws - bearing_rad + np.pi) % (2 * np.pi) - np.pi)))]

    def with_descriptors(self, descriptors: DescriptorSet) -> TopoMap:
        """The same map with a descriptor per view."""
        return TopoMap(self.poses, self.views, self.view_node, self.edges, descriptors, self.camera)

    def _check_node(self, node: int) -> None:
        if not (isinstance(node, (int, np.integer)) and 0 <= node < self.num_nodes):
            raise NodeNotInMapError(f"node {node!r} is not in the map (nodes 0..{self.num_nodes - 1})")

    def _graph(self, weight: str):
        if weight not in self._adjacency:
            if weight == "hops":
                w = np.ones(self.num_edges)
            elif weight == "metric":
                a, b = self.poses[self.edges[:, 0], :2], self.poses[self.edges[:, 1], :2]
                # csgraph treats explicit zeros as missing edges: keep coincident nodes joined.
                w = np.maximum(np.linalg.norm(a - b, axis=1), 1e-9)
            else:
                raise ValueError(f"weight must be 'hops' or 'metric', got {weight!r}")
            n = self.num_nodes
            self._adjacency[weight] = coo_matrix(
                (np.concatenate([w, w]), (np.concatenate(self.edges.T[::-1]), np.concatenate(self.edges.T))),
                shape=(n, n),
            ).tocsr()
        return self._adjacency[weight]

    def shortest_path(self, start: int, goal: int, *, weight: str = "hops") -> np.ndarray:
        """Γ: node indices from ``start`` to ``goal`` inclusive, by Dijkstra.

        Args:
            weight: 'hops' (equal edge weights, the paper's choice for equally spaced nodes) or
                'metric' (edge length in metres).

        Raises:
            NodeNotInMapError: start or goal is not a node.
            UnreachableGoalError: the goal lies in another connected component.
        """
        self._check_node(start)
        self._check_node(goal)
        dist, pred = dijkstra(self._graph(weight), directed=False, indices=int(start), return_predecessors=True)
        if not np.isfinite(dist[goal]):
            raise UnreachableGoalError(f"node {goal} cannot be reached from node {start}: no path in the map joins them")
        path = [int(goal)]
        while path[-1] != start:
            path.append(int(pred[path[-1]]))
        return np.array(path[::-1], dtype=np.int64)

    def path_length_m(self, path: np.ndarray) -> float:
        """Metric length of a node path (sum of straight segments between node positions)."""
        xy = self.poses[np.asarray(path), :2]
        return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())

    def components(self) -> np.ndarray:
        """(N,) connected-component label of each node."""
        if self.num_nodes == 0:
            return np.zeros(0, dtype=np.int64)
        _, labels = connected_components(self._graph("hops"), directed=False)
        return labels.astype(np.int64)

    def neighbours(self, node: int) -> np.ndarray:
        """Nodes joined to ``node`` by an edge."""
        self._check_node(node)
        return self._graph("hops")[node].indices.astype(np.int64)
