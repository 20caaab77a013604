"""Place recognition on simulator maps: recall@1 per scene and condition, and timings per descriptor backend.

Usage: MUJOCO_GL=egl python benchmarks/vpr_eval.py [--scenes apartment:0,corridor:0,office:0] [--backends hog,thumbnail]

The recall figures are those of ``egonav evaluate vpr`` (``egonav.vpr.evaluation``: a map collected under
the default lighting, queries along its longest path) for each scene alone, under three conditions (same
lighting; the shifted lighting; 0.15 m lateral offset, alternate sides): recall@1 within 0, ±1 and ±2
graph hops of the true nearest node for single-image global matching, window tracking along Γ and
sequence localization (5 keyframes). Then the per-image, per-window-match and 10,000-node
sequence-localization times (one thread for the learned backends' runtimes).
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import time_ms

from egonav.localization import LocalizationConfig, PathTracker, SequenceLocalizer
from egonav.sim.robot import RobotConfig
from egonav.topomap import DescriptorSet, MapView, TopoMap
from egonav.vpr import VprConfig, make_descriptor
from egonav.vpr.evaluation import MODES, QueryConditions, evaluate_vpr
from egonav.vpr.matching import NodeDescriptors

CONDITIONS = {"same light": QueryConditions(), "shifted light": QueryConditions(lighting_shift=True),
              "0.15 m offset": QueryConditions(offset_m=0.15)}


def _cell(recall: dict) -> str:
    return " / ".join(f"{recall[k]:.2f}" for k in ("exact", "pm1", "pm2"))


def evaluate(scenes: list[tuple[str, int]], backends: list[str], robot: RobotConfig) -> None:
    configs = {name: VprConfig(backend=name) for name in backends}
    print("recall@1 (exact / ±1 / ±2 nodes)\n")
    print("| scene | condition | backend | global single image | window tracking | sequence (5 keyframes) |")
    print("|---|---|---|---|---|---|")
    for family, seed in scenes:
        for condition, conditions in CONDITIONS.items():
            records = evaluate_vpr(configs, [(family, seed)], conditions, robot)
            for name in backends:
                by_mode = {r["mode"]: r["recall_at_1"] for r in records if r["backend"] == name}
                cells = " | ".join(_cell(by_mode[m]) for m in MODES)
                print(f"| {family}-{seed} | {condition} | {name} | {cells} |", flush=True)


def timings(backends: list[str], robot: RobotConfig) -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (robot.height_px, robot.width_px, 3), dtype=np.uint8)
    print(f"\ntimings ({robot.width_px}×{robot.height_px} input, median)\n")
    print("| backend | describe one image | window match (11 nodes) | sequence localization, 10,000 nodes, 5 keyframes |")
    print("|---|---|---|---|")
    for name in backends:
        backend = make_descriptor(VprConfig(backend=name))
        t_desc = time_ms(lambda: backend.describe([image]), 50)[0]
        n = 10_000
        vectors = rng.standard_normal((n, backend.dim)).astype(np.float32)
        vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
        rgb = np.zeros((16, 16, 3), np.uint8)
        big = TopoMap(np.column_stack([np.arange(n) * 0.25, np.zeros(n), np.zeros(n)]),
                      tuple(MapView(rgb, None, 0, i, 0.0) for i in range(n)), np.arange(n),
                      np.column_stack([np.arange(n - 1), np.arange(1, n)]), DescriptorSet(backend.name, vectors))
        nodes = NodeDescriptors.for_backend(big, backend)
        tracker = PathTracker(np.arange(n), nodes, LocalizationConfig())
        t_window = time_ms(lambda: tracker.step(vectors[tracker.m]), 200)[0]
        seq = SequenceLocalizer(big, nodes, LocalizationConfig())
        t_seq = time_ms(lambda: seq.match(vectors[100:105]), 10)[0]
        label = f"{name} ({backend.runtime}, 1 thread)" if hasattr(backend, "runtime") else name
        print(f"| {label} | {t_desc:.2f} ms | {t_window:.3f} ms | {t_seq:.1f} ms |")
    try:
        import torch

        from egonav.vpr.mixvpr import MixVPR, MixVprBackend
    except ImportError:
        print("| mixvpr-4096 | torch not installed | | |")
        return
    if "vpr-sim" in backends:
        torch.set_num_threads(1)
        backend = make_descriptor(VprConfig(backend="vpr-sim", runtime="torch"))
        print(f"| vpr-sim (torch, 1 thread) | {time_ms(lambda: backend.describe([image]), 50)[0]:.2f} ms | as above | as above |")
    torch.set_num_threads(2)
    backend = MixVprBackend.torch(MixVPR())  # untrained weights: the same arithmetic as the released model
    t_desc = time_ms(lambda: backend.describe([image]), 10)[0]
    print(f"| mixvpr-4096 (torch, 2 threads) | {t_desc:.1f} ms | as above | as above (D = 4096: larger product) |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="apartment:0,corridor:0,office:0")
    parser.add_argument("--backends", default="hog,thumbnail,vpr-sim")
    parser.add_argument("--timings-only", action="store_true")
    args = parser.parse_args()
    scenes = [(s.split(":")[0], int(s.split(":")[1])) for s in args.scenes.split(",")]
    robot = RobotConfig()
    backends = args.backends.split(",")
    if not args.timings_only:
        evaluate(scenes, backends, robot)
    timings(backends, robot)


if __name__ == "__main__":
    main()
