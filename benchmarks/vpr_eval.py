"""Place recognition on simulator maps: recall@1 and timings per descriptor backend.

Usage: MUJOCO_GL=egl python benchmarks/vpr_eval.py [--scenes apartment:0,corridor:0,office:0]

For each scene a map is collected under the default lighting; traversals along a long map path are
rendered under three conditions (same lighting; the shifted lighting; 0.15 m lateral offset). Printed:
recall@1 within 0, ±1 and ±2 graph hops of the true nearest node for single-image global matching,
window tracking along Γ (the agent's localizer) and sequence localization against the whole map (5
keyframes), then the per-image, per-window-match and 10,000-node sequence-localization times.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path
from timing import time_ms

from egonav.localization import LocalizationConfig, PathTracker, SequenceLocalizer
from egonav.sim.collect import collect_map
from egonav.sim.layouts import generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.matching import NodeDescriptors, describe_map

CONDITIONS = {"same light": (Lighting(), 0.0), "shifted light": (Lighting.shifted(), 0.0),
              "0.15 m offset": (Lighting(), 0.15)}
BACKENDS = ("hog", "thumbnail")
KEYFRAMES = 5


def _queries(topomap: TopoMap, path: np.ndarray, offset: float) -> np.ndarray:
    xy = topomap.poses[path, :2]
    out = []
    for a, b, yaw in zip(xy[:-1], xy[1:], topomap.poses[path[:-1], 2]):
        for f in (0.0, 0.5):
            p = a + f * (b - a)
            out.append((p[0] - np.sin(yaw) * offset, p[1] + np.cos(yaw) * offset, yaw))
    return np.array(out)


def _recall(errors: list[int]) -> str:
    e = np.array(errors)
    return " / ".join(f"{np.mean(e <= k):.2f}" for k in (0, 1, 2))


def evaluate(scenes: list[tuple[str, int]], robot: RobotConfig) -> None:
    rows = []
    for family, seed in scenes:
        scene = generate_scene(family, seed)
        renderer = MujocoRenderer(scene, robot)
        base_map = collect_map(scene, robot, renderer=renderer)
        far = int(np.argmax(np.linalg.norm(base_map.poses[:, :2] - base_map.poses[0, :2], axis=1)))
        path = base_map.shortest_path(0, far)
        e = base_map.edges
        adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(base_map.num_nodes,) * 2)
        hops = shortest_path(adj, directed=False, unweighted=True)
        for condition, (lighting, offset) in CONDITIONS.items():
            renderer.set_lighting(lighting)
            poses = _queries(base_map, path, offset)
            images = [renderer.render(p).rgb for p in poses]
            truth = [int(np.argmin(np.linalg.norm(base_map.poses[:, :2] - p[:2], axis=1))) for p in poses]
            for name in BACKENDS:
                backend = make_descriptor(VprConfig(backend=name))
                topomap = base_map.with_descriptors(describe_map(base_map, backend))
                nodes = NodeDescriptors(topomap, backend.name, backend.dim)
                q = backend.describe(images)
                glob = [hops[int(np.argmax(nodes.similarity(d))), t] for d, t in zip(q, truth)]
                tracker = PathTracker(path, nodes, LocalizationConfig())
                track = [hops[tracker.step(d).matched_node, t] for d, t in zip(q, truth)]
                seq = SequenceLocalizer(topomap, nodes, LocalizationConfig())
                keyframes = q[::2]  # one keyframe per node spacing
                seq_err = [hops[seq.match(keyframes[k - KEYFRAMES + 1:k + 1]).node, truth[2 * k]]
                           for k in range(KEYFRAMES - 1, len(keyframes))]
                rows.append((f"{family}-{seed}", condition, name, _recall(glob), _recall(track), _recall(seq_err)))
        renderer.close()
    print("recall@1 (exact / ±1 / ±2 nodes)\n")
    print("| scene | condition | backend | global single image | window tracking | sequence (5 keyframes) |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def timings(robot: RobotConfig) -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (robot.height_px, robot.width_px, 3), dtype=np.uint8)
    print(f"\ntimings ({robot.width_px}×{robot.height_px} input, median)\n")
    print("| backend | describe one image | window match (11 nodes) | sequence localization, 10,000 nodes, 5 keyframes |")
    print("|---|---|---|---|")
    for name in BACKENDS:
        backend = make_descriptor(VprConfig(backend=name))
        t_desc = time_ms(lambda: backend.describe([image]), 50)[0]
        n = 10_000
        vectors = rng.standard_normal((n, backend.dim)).astype(np.float32)
        vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
        rgb = np.zeros((16, 16, 3), np.uint8)
        big = TopoMap(np.column_stack([np.arange(n) * 0.25, np.zeros(n), np.zeros(n)]),
                      tuple(MapView(rgb, None, 0, i, 0.0) for i in range(n)), np.arange(n),
                      np.column_stack([np.arange(n - 1), np.arange(1, n)]), DescriptorSet(backend.name, vectors))
        nodes = NodeDescriptors(big, backend.name, backend.dim)
        tracker = PathTracker(np.arange(n), nodes, LocalizationConfig())
        t_window = time_ms(lambda: tracker.step(vectors[tracker.m]), 200)[0]
        seq = SequenceLocalizer(big, nodes, LocalizationConfig())
        t_seq = time_ms(lambda: seq.match(vectors[100:105]), 10)[0]
        print(f"| {name} | {t_desc:.2f} ms | {t_window:.3f} ms | {t_seq:.1f} ms |")
    try:
        import torch

        from egonav.vpr.mixvpr import MixVPR, MixVprBackend
    except ImportError:
        print("| mixvpr-4096 | torch not installed | | |")
        return
    torch.set_num_threads(2)
    backend = MixVprBackend(MixVPR())  # untrained weights: the same arithmetic as the released model
    t_desc = time_ms(lambda: backend.describe([image]), 10)[0]
    print(f"| mixvpr-4096 (torch, 2 threads) | {t_desc:.1f} ms | as above | as above (D = 4096: larger product) |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="apartment:0,corridor:0,office:0")
    parser.add_argument("--timings-only", action="store_true")
    args = parser.parse_args()
    scenes = [(s.split(":")[0], int(s.split(":")[1])) for s in args.scenes.split(",")]
    robot = RobotConfig()
    if not args.timings_only:
        evaluate(scenes, robot)
    timings(robot)


if __name__ == "__main__":
    main()
