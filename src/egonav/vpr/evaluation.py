"""Place-recognition evaluation on simulator maps (``egonav evaluate vpr``).

For each scene a map is collected under the default lighting (the mapping tour, a node every 0.25 m).
Queries lie along the map's longest shortest path (from node 0 to the node farthest from it), two per
edge (at the node and half-way to the next), displaced ``offset_m`` to alternate sides of the path
(the other side, or no offset, where the robot would not fit) and turned by ``yaw_deg`` alternately
left and right, rendered under the default or the shifted lighting. Truth is the map node nearest the
query's position; an answer is scored by its hops in the map graph from the truth: exact (0), ±1, ±2.

Three modes, each the way egonav uses descriptors: ``single`` (global best match of one image against
every node), ``window`` (the agent's path tracker along the path, fed the queries in order) and
``sequence`` (the sequence localizer against the whole map, five keyframes a node spacing apart).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path

from egonav.localization import LocalizationConfig, PathTracker, SequenceLocalizer
from egonav.sim.collect import collect_map
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.topomap import TopoMap
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.matching import NodeDescriptors, describe_map

__all__ = ["MODES", "QueryConditions", "evaluate_vpr", "format_recall_table", "query_poses"]

MODES = ("single", "window", "sequence")
KEYFRAMES = 5


@dataclass(frozen=True)
class QueryConditions:
    """How queries differ from the map: lateral offset (m), heading change (deg), lighting."""

    offset_m: float = 0.0
    yaw_deg: float = 0.0
    lighting_shift: bool = False

    def describe(self) -> str:
        light = "shifted light" if self.lighting_shift else "same light"
        return f"{self.offset_m:.2f} m, ±{self.yaw_deg:g}°, {light}"


def query_poses(topomap: TopoMap, path: np.ndarray, free: FreeSpace, conditions: QueryConditions) -> np.ndarray:
    """(Q, 3) query poses along ``path`` (node indices): see the module doc."""
    xy, yaws = topomap.poses[path, :2], topomap.poses[path, 2]
    out = []
    for k, (a, b, yaw) in enumerate(zip(xy[:-1], xy[1:], yaws[:-1])):
        for f in (0.0, 0.5):
            i = 2 * k + int(f > 0)
            p = a + f * (b - a)
            left = np.array([-np.sin(yaw), np.cos(yaw)])
            side = 1.0 if i % 2 == 0 else -1.0
            for offset in (side * conditions.offset_m, -side * conditions.offset_m, 0.0):
                if free.is_free(p + offset * left):
                    break
            turn = np.radians(conditions.yaw_deg) * (1.0 if (i // 2) % 2 == 0 else -1.0)
            q = p + offset * left
            out.append((q[0], q[1], yaw + turn))
    return np.array(out)


def _recall(errors: np.ndarray) -> dict[str, float]:
    return {key: float(np.mean(errors <= k)) for key, k in (("exact", 0), ("pm1", 1), ("pm2", 2))}


def evaluate_vpr(backends: dict[str, VprConfig], scenes: Sequence[tuple[str, int]], conditions: QueryConditions,
                 robot: RobotConfig | None = None, log=None) -> list[dict]:
    """One record per backend (by its label in ``backends``) and mode: ``{"backend", "mode", "recall_at_1":
    {"exact", "pm1", "pm2"}, "queries", "scenes", "conditions"}``, hops pooled over all scenes' queries."""
    robot = robot or RobotConfig()
    made = {label: make_descriptor(c) for label, c in backends.items()}
    errors = {(label, m): [] for label in made for m in MODES}
    for family, seed in scenes:
        scene = generate_scene(family, seed)
        free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
        renderer = MujocoRenderer(scene, robot)
        try:
            base_map = collect_map(scene, robot, renderer=renderer)
            far = int(np.argmax(np.linalg.norm(base_map.poses[:, :2] - base_map.poses[0, :2], axis=1)))
            path = base_map.shortest_path(0, far)
            e = base_map.edges
            adjacency = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(base_map.num_nodes,) * 2)
            hops = shortest_path(adjacency, directed=False, unweighted=True)
            renderer.set_lighting(Lighting.shifted() if conditions.lighting_shift else Lighting())
            poses = query_poses(base_map, path, free, conditions)
            images = [renderer.render(p, labels=False).rgb for p in poses]
        finally:
            renderer.close()
        truth = np.array([int(np.argmin(np.linalg.norm(base_map.poses[:, :2] - p[:2], axis=1))) for p in poses])
        for label, backend in made.items():
            topomap = base_map.with_descriptors(describe_map(base_map, backend))
            nodes = NodeDescriptors.for_backend(topomap, backend)
            q = backend.describe(images)
            errors[label, "single"] += [hops[int(np.argmax(nodes.similarity(d))), t] for d, t in zip(q, truth)]
            tracker = PathTracker(path, nodes, LocalizationConfig())
            errors[label, "window"] += [hops[tracker.step(d).matched_node, t] for d, t in zip(q, truth)]
            localizer = SequenceLocalizer(topomap, nodes, LocalizationConfig())
            keyframes = q[::2]  # one keyframe per node spacing
            errors[label, "sequence"] += [
                hops[localizer.match(keyframes[k - KEYFRAMES + 1:k + 1]).node, truth[2 * k]]
                for k in range(KEYFRAMES - 1, len(keyframes))]
        if log:
            log(f"{family}-{seed}: {len(poses)} queries on {base_map.num_nodes} nodes")
    cond = {"offset_m": conditions.offset_m, "yaw_deg": conditions.yaw_deg, "lighting_shift": conditions.lighting_shift}
    return [{"backend": name, "mode": mode, "recall_at_1": _recall(np.asarray(errs)), "queries": len(errs),
             "scenes": [f"{f}-{s}" for f, s in scenes], "conditions": cond}
            for (name, mode), errs in errors.items()]


def format_recall_table(records: Sequence[dict]) -> str:
    """Markdown table: one row per backend, recall@1 exact / ±1 / ±2 per mode."""
    by_backend: dict[str, dict[str, dict]] = {}
    for r in records:
        by_backend.setdefault(r["backend"], {})[r["mode"]] = r["recall_at_1"]
    lines = ["| backend | " + " | ".join(f"{m} (exact / ±1 / ±2)" for m in MODES) + " |",
             "|---" * (len(MODES) + 1) + "|"]
    for name, modes in by_backend.items():
        cells = [" / ".join(f"{modes[m][k]:.2f}" for k in ("exact", "pm1", "pm2")) for m in MODES]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
