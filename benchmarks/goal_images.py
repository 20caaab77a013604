"""Goals as images: does place recognition over the whole map find the goal node of the published episodes?

Usage: MUJOCO_GL=egl python benchmarks/goal_images.py [--level short] [--vpr hog,vpr-sim] [--cache DIR]

For each episode (seeds 0–29 of the level) three goal photographs of the goal node are tried: the map's own
view ("map view", what a user picks from `egonav map show`), a fresh render at that view's pose ("re-render")
and a render 0.15 m to the side and turned 10° ("offset 0.15 m, 10°"). A photograph is "right" when the
node found is the goal node, "near" when it lies within 0.5 m of it, "refused" when the match was ambiguous
(egonav.localization.goal, default thresholds). Prints one table row per backend and photograph kind.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from egonav.bench.runner import RunOptions, find_episode
from egonav.geometry import Pose2D
from egonav.localization.goal import AmbiguousGoalError, find_goal_node
from egonav.vpr import VprConfig, make_descriptor

KINDS = ("map view", "re-render", "offset 0.15 m, 10°")


def photographs(world, node: int) -> dict[str, np.ndarray]:
    topomap = world.topomap
    view = topomap.views_of(node)[0]
    x, y, _ = topomap.poses[node]
    yaw = topomap.views[view].yaw
    offset = Pose2D(x, y, yaw) @ Pose2D(0.0, 0.15, math.radians(10.0))
    return {KINDS[0]: topomap.views[view].rgb,
            KINDS[1]: world.renderer.render(np.array([x, y, yaw]), labels=False).rgb,
            KINDS[2]: world.renderer.render(offset.as_array(), labels=False).rgb}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level", default="short")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--vpr", default="hog,vpr-sim")
    parser.add_argument("--cache", type=Path, default=None, help="map cache folder (as the benchmark's)")
    args = parser.parse_args()
    options = RunOptions(cache_dir=str(args.cache) if args.cache else None)
    print("| backend | photograph | right | near (≤ 0.5 m) | refused | wrong | median confidence | n |")
    print("|---|---|---|---|---|---|---|---|")
    for backend_name in args.vpr.split(","):
        backend = make_descriptor(VprConfig(backend=backend_name))
        outcomes = {kind: [] for kind in KINDS}
        for seed in range(args.episodes):
            episode, world = find_episode(args.level, seed, options, backend)
            goal_xy = world.topomap.poses[episode.goal_node, :2]
            for kind, image in photographs(world, episode.goal_node).items():
                try:
                    match = find_goal_node(world.topomap, image, backend)
                except AmbiguousGoalError:
                    outcomes[kind].append(("refused", 0.0))
                    continue
                off = float(np.linalg.norm(world.topomap.poses[match.node, :2] - goal_xy))
                verdict = "right" if match.node == episode.goal_node else "near" if off <= 0.5 else "wrong"
                outcomes[kind].append((verdict, match.confidence))
        for kind, rows in outcomes.items():
            counts = {v: sum(r[0] == v for r in rows) for v in ("right", "near", "refused", "wrong")}
            confidence = np.median([c for v, c in rows if v != "refused"] or [float("nan")])
            print(f"| {backend.name} | {kind} | {counts['right']} | {counts['near']} | {counts['refused']} | "
                  f"{counts['wrong']} | {confidence:.2f} | {len(rows)} |")


if __name__ == "__main__":
    main()
