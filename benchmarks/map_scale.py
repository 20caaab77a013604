"""Maps that scale: `map build` peak memory by recording length, and sequence localization by map size.

Usage: python benchmarks/map_scale.py [--frames 1500,15000] [--nodes 10000,100000,1000000] [--src PATH]

Part 1 writes a synthetic 320×240 RGB-D recording of each length (frames every 2 cm: a robot at 0.4 m/s
recording at 20 Hz, back and forth along a 30 m corridor) and runs `egonav map build` on it in a fresh
process, reporting that process's peak resident memory (`--src` runs another checkout's egonav, for a
before/after). Part 2 times the sequence localizer (5 keyframes, 256-d unit descriptors, a chain map with a
loop) at each map size: its set-up and one whole-map match.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MEASURE = """
import resource, sys, time
from egonav.cli import main
start = time.perf_counter()
try:
    main(sys.argv[1:], standalone_mode=False)
finally:
    print(f"PEAK {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB "
          f"TIME {time.perf_counter() - start:.1f} s", file=sys.stderr)
"""


def corridor_poses(frames: int, step_m: float = 0.02, length_m: float = 30.0) -> np.ndarray:
    """(frames, 3) poses back and forth along the x axis, ``step_m`` apart, turning round at the ends."""
    s = np.arange(frames) * step_m
    lap = np.floor(s / length_m).astype(int)
    along = s - lap * length_m
    x = np.where(lap % 2 == 0, along, length_m - along)
    yaw = np.where(lap % 2 == 0, 0.0, np.pi)
    return np.column_stack([x, 0.3 * (lap % 2), yaw])


def build_memory(frames: int, src: str | None) -> str:
    from egonav.topomap.synthetic import write_recording

    with tempfile.TemporaryDirectory() as tmp:
        images, poses, depth = write_recording(Path(tmp) / "rec", [corridor_poses(frames)], image_size=(240, 320))
        env = {**os.environ, **({"PYTHONPATH": src} if src else {})}
        done = subprocess.run([sys.executable, "-c", MEASURE, "map", "build", "--images", str(images), "--poses",
                               str(poses), "--depth", str(depth), "--out", str(Path(tmp) / "map")],
                              env=env, capture_output=True, text=True)
        report = [line for line in done.stderr.splitlines() if line.startswith("PEAK")]
        if done.returncode != 0 or not report:
            return f"failed: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}"
        summary = done.stdout.strip().splitlines()[-1]
        return f"{report[0].split()[1]} MB peak, {report[0].split()[4]} s ({summary.split(': ', 1)[1]})"


def localization_cost(nodes: int, dim: int = 256, seed: int = 0) -> tuple[float, float]:
    """(set-up s, one match s) of the sequence localizer on a chain of ``nodes`` nodes closed into a loop."""
    from egonav.localization import LocalizationConfig, SequenceLocalizer
    from egonav.topomap import DescriptorSet, MapView, TopoMap
    from egonav.vpr.matching import NodeDescriptors

    rng = np.random.default_rng(seed)
    vectors = rng.standard_normal((nodes, dim)).astype(np.float32)
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    pixel = np.zeros((1, 1, 3), np.uint8)  # one shared 1×1 image: the views' pixels play no part here
    views = tuple(MapView(pixel, None, 0, i, float(i)) for i in range(nodes))
    chain = np.arange(nodes)
    edges = np.column_stack([chain, (chain + 1) % nodes])
    edges = np.sort(edges, axis=1)
    poses = np.column_stack([chain * 0.25, np.zeros(nodes), np.zeros(nodes)])
    topomap = TopoMap(poses, views, chain.astype(np.int64), edges, DescriptorSet("bench", vectors))
    start = time.perf_counter()
    descriptors = NodeDescriptors(topomap, "bench", dim)
    localizer = SequenceLocalizer(topomap, descriptors, LocalizationConfig())
    setup = time.perf_counter() - start
    keyframes = vectors[nodes // 2: nodes // 2 + LocalizationConfig().sequence_keyframes]
    keyframes = keyframes + 0.05 * rng.standard_normal(keyframes.shape).astype(np.float32)
    start = time.perf_counter()
    match = localizer.match(keyframes / np.linalg.norm(keyframes, axis=1, keepdims=True))
    elapsed = time.perf_counter() - start
    assert abs(match.node - (nodes // 2 + len(keyframes) - 1)) <= 2, match
    return setup, elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="1500,15000")
    parser.add_argument("--nodes", default="10000,100000,1000000")
    parser.add_argument("--src", default=None, help="PYTHONPATH of the egonav to measure (default: this one)")
    args = parser.parse_args()
    print("| recording | `egonav map build` |\n|---|---|")
    for frames in (int(f) for f in args.frames.split(",") if f):
        print(f"| {frames} frames, 320×240 RGB-D | {build_memory(frames, args.src)} |", flush=True)
    print("\n| map nodes | localizer set-up | whole-map sequence match (5 keyframes) |\n|---|---|---|")
    for nodes in (int(n) for n in args.nodes.split(",") if n):
        setup, match = localization_cost(nodes)
        print(f"| {nodes:,} | {setup:.2f} s | {match * 1e3:.0f} ms |", flush=True)


if __name__ == "__main__":
    main()
