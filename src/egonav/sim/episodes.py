"""Benchmark episodes: start and goal on map nodes, by geodesic distance level, fully set by (level, seed).

The seed picks the scene (among the evaluation scenes that have routes of that length), the start and
goal nodes, a small perturbation of the start pose and, with dynamic obstacles, the walkers who cross the
route (:mod:`egonav.sim.crowd`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egonav.sim.crowd import Walker
from egonav.sim.freespace import FreeSpace
from egonav.topomap import TopoMap

__all__ = ["DYNAMIC_PEOPLE", "EVAL_SCENES", "INATTENTIVE_FRACTION", "LEVELS", "PUBLISHED_SEEDS", "TUNING_SCENES", "Episode", "custom_episode",
           "sample_episode"]

LEVELS: dict[str, tuple[float, float]] = {"short": (3.0, 10.0), "medium": (10.0, 20.0), "long": (20.0, math.inf)}
"""Geodesic start-goal distance ranges in metres: short < 10 m, medium 10–20 m, long > 20 m."""

EVAL_SCENES: tuple[tuple[str, int], ...] = (
    ("apartment", 0), ("apartment", 1), ("apartment", 2), ("corridor", 0), ("corridor", 1), ("office", 0),
    ("office", 1), ("playroom", 0), ("playroom", 1), ("bedroom", 0), ("bedroom", 1), ("apartment", 3),
)
"""The twelve evaluation scenes (as the paper's twelve), as (family, seed)."""

TUNING_SCENES: tuple[tuple[str, int], ...] = (
    ("apartment", 100), ("corridor", 100), ("office", 100), ("playroom", 100), ("bedroom", 100),
)
"""Five held-out scenes for parameter tuning, disjoint from the evaluation scenes."""

PUBLISHED_SEEDS: dict[str, tuple[int, ...]] = {level: tuple(range(30)) for level in LEVELS}
"""The default episode seeds of every level (30 episodes each)."""

_START_OFFSET_M = 0.05
_CROSSING_HALF_M = 3.0
DYNAMIC_PEOPLE = 2
"""The crowd of the benchmark's ``--dynamic`` episodes (Table VII)."""
INATTENTIVE_FRACTION = 0.2
"""The share of the benchmark's walkers who do not see the robot (they walk into it if it is in their way)."""
_START_HEADING_RAD = math.radians(5.0)


@dataclass(frozen=True)
class Episode:
    """One navigation task in one scene."""

    level: str
    seed: int
    family: str
    scene_seed: int
    start_node: int
    goal_node: int
    start_pose: tuple[float, float, float]
    goal_xy: tuple[float, float]
    geodesic_m: float
    map_path_m: float
    people: tuple[Walker, ...] = ()

    @property
    def scene_name(self) -> str:
        return f"{self.family}-{self.scene_seed}"


def _level_rng(level: str, seed: int) -> np.random.Generator:
    if level not in LEVELS:
        raise ValueError(f"unknown level {level!r}; allowed: {', '.join(LEVELS)}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"episode seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([list(LEVELS).index(level), int(seed)])


def scene_order(level: str, seed: int, scenes: tuple[tuple[str, int], ...] = EVAL_SCENES) -> list[tuple[str, int]]:
    """The scenes in the order the episode (level, seed) tries them."""
    rng = _level_rng(level, seed)
    return [scenes[i] for i in rng.permutation(len(scenes))]


def sample_episode(level: str, seed: int, family: str, scene_seed: int, topomap: TopoMap, free: FreeSpace,
                   *, dynamic_people: int = 0, tries: int = 60) -> Episode | None:
    """The episode (level, seed) in one scene, or None when the scene has no route in the level's range."""
    lo, hi = LEVELS[level]
    rng = np.random.default_rng([list(LEVELS).index(level), int(seed), 7])
    node_xy = topomap.poses[:, :2]
    node_free = free.is_free(node_xy)
    candidates = np.flatnonzero(node_free)
    if len(candidates) < 2:
        return None
    for _ in range(tries):
        start = int(rng.choice(candidates))
        field = free.geodesic_from(node_xy[start])
        ij = free.grid.cell_of(node_xy[candidates])
        dist = field[ij[:, 0], ij[:, 1]]
        goals = candidates[(dist >= lo) & (dist < hi) & np.isfinite(dist)]
        if len(goals) == 0:
            continue
        goal = int(rng.choice(goals))
        try:
            map_path = topomap.shortest_path(start, goal, weight="metric")
        except ValueError:
            continue
        if not _views_face_along(topomap, topomap.shortest_path(start, goal, weight="hops")):
            continue
        route = topomap.shortest_path(start, goal, weight="hops")
        start_pose = _perturbed_start(_facing_pose(topomap, route), free, rng)
        people = _crossing_people(topomap.poses[map_path, :2], free, rng, dynamic_people)
        return Episode(level, int(seed), family, int(scene_seed), start, goal, start_pose,
                       tuple(float(v) for v in node_xy[goal]), float(dist[candidates == goal][0]),
                       topomap.path_length_m(map_path), people)
    return None


def custom_episode(topomap: TopoMap, free: FreeSpace, family: str, scene_seed: int, start_node: int,
                   goal_node: int) -> Episode:
    """An episode of one's own choice in a scene (level ``custom``): the robot starts on ``start_node``
    facing along the map's route to ``goal_node``.

    Raises:
        NodeNotInMapError, UnreachableGoalError: a node the map lacks, or no route between them.
        ValueError: the start or goal node does not lie in the scene's free space, or they coincide.
    """
    route = topomap.shortest_path(start_node, goal_node, weight="hops")
    if len(route) < 2:
        raise ValueError(f"start node {start_node} is the goal node")
    node_xy = topomap.poses[:, :2]
    for role, node in (("start", start_node), ("goal", goal_node)):
        if not free.is_free(node_xy[node]):
            raise ValueError(f"{role} node {node} at {np.round(node_xy[node], 2).tolist()} m is not in the scene's "
                             "free space (a map of another scene?)")
    ij = free.grid.cell_of(node_xy[goal_node][None])[0]
    geodesic = float(free.geodesic_from(node_xy[start_node])[ij[0], ij[1]])
    pose = _facing_pose(topomap, route)
    return Episode("custom", 0, family, int(scene_seed), int(start_node), int(goal_node),
                   tuple(float(v) for v in pose), tuple(float(v) for v in node_xy[goal_node]), geodesic,
                   topomap.path_length_m(topomap.shortest_path(start_node, goal_node, weight="metric")))


_FACING_TOLERANCE_RAD = np.radians(60.0)


def _views_face_along(topomap: TopoMap, path: np.ndarray) -> bool:
    """Whether every node of the route has a view recorded facing its next node (within 60°), so the
    route runs the way the map was seen, as image-goal navigation on a recorded route assumes."""
    xy = topomap.poses[:, :2]
    yaws = np.array([v.yaw for v in topomap.views])
    for a, b in zip(path[:-1], path[1:]):
        bearing = np.arctan2(*(xy[b] - xy[a])[::-1])
        offsets = np.abs((yaws[topomap.view_node == a] - bearing + np.pi) % (2 * np.pi) - np.pi)
        if offsets.min() > _FACING_TOLERANCE_RAD:
            return False
    return True


def _facing_pose(topomap: TopoMap, route: np.ndarray) -> np.ndarray:
    """The start node's position with the heading of its view that faces the route's first edge."""
    a, b = int(route[0]), int(route[1])
    bearing = np.arctan2(*(topomap.poses[b, :2] - topomap.poses[a, :2])[::-1])
    yaw = topomap.views[topomap.view_facing(a, bearing)].yaw
    return np.array([topomap.poses[a, 0], topomap.poses[a, 1], yaw])


def _perturbed_start(pose: np.ndarray, free: FreeSpace, rng: np.random.Generator) -> tuple[float, float, float]:
    for _ in range(20):
        x = pose[0] + rng.normal(0, _START_OFFSET_M)
        y = pose[1] + rng.normal(0, _START_OFFSET_M)
        if free.is_free(np.array([x, y])):
            return (float(x), float(y), float(pose[2] + rng.normal(0, _START_HEADING_RAD)))
    return (float(pose[0]), float(pose[1]), float(pose[2]))


def _crossing_people(route: np.ndarray, free: FreeSpace, rng: np.random.Generator, count: int,
                     inattentive_fraction: float = INATTENTIVE_FRACTION) -> tuple[Walker, ...]:
    """Walkers crossing the route at random points of its middle 60 %: goals up to 3 m to either side
    (shortened until they lie in free space), a start somewhere between them, a preferred speed of
    0.5–1.4 m/s, pauses of 0.5–2 s at the goals, and a fraction ``inattentive_fraction`` who ignore the robot."""
    people = []
    if count == 0 or len(route) < 4:
        return ()
    for _ in range(count * 10):
        if len(people) == count:
            break
        k = int(rng.integers(int(0.2 * len(route)), max(int(0.8 * len(route)), int(0.2 * len(route)) + 1)))
        k = min(max(k, 1), len(route) - 2)
        tangent = route[k + 1] - route[k - 1]
        normal = np.array([-tangent[1], tangent[0]]) / (np.linalg.norm(tangent) + 1e-9)
        ends = [route[k] + normal * _CROSSING_HALF_M, route[k] - normal * _CROSSING_HALF_M]
        for i, sign in enumerate((1.0, -1.0)):
            for frac in np.linspace(1.0, 0.1, 10):
                end = route[k] + sign * normal * _CROSSING_HALF_M * frac
                if free.is_free(end):
                    ends[i] = end
                    break
        if not (free.is_free(ends[0]) and free.is_free(ends[1])):
            continue
        start = ends[0] + (ends[1] - ends[0]) * float(rng.random())
        if not free.is_free(start):
            start = ends[0]
        people.append(Walker(tuple(map(float, start)), tuple(map(float, ends[0])), tuple(map(float, ends[1])),
                             float(rng.uniform(0.5, 1.4)), float(rng.uniform(0.5, 2.0)),
                             bool(rng.random() >= inattentive_fraction)))
    return tuple(people)
