"""The agent step by stage, one inference thread, on the same recorded simulator observations for every configuration.

Usage: MUJOCO_GL=egl python benchmarks/agent_speed.py [--episodes 2] [--level medium] [--cache DIR] [--threads 1]

Drives ``--episodes`` published episodes of the `egonav` preset (map-poses, HOG) in the simulator, keeps every
observation, then replays them open-loop to an agent of each configuration below (rendering excluded: only
``agent.step`` is timed). The same frames go to every configuration, so their stage times compare directly.
An agent that stops (goal reached, lost) is reset and goes on with the next frame.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

CONFIGS = (
    ("egonav, map-poses", "egonav", {}),
    ("egonav, gnm-sim on torch", "egonav", {"prediction.predictor": "gnm-sim", "prediction.runtime": "torch"}),
    ("egonav, gnm-sim on onnxruntime", "egonav", {"prediction.predictor": "gnm-sim", "prediction.runtime": "onnxruntime"}),
    ("egonav, vpr-sim + gnm-sim on onnxruntime", "egonav", {"prediction.predictor": "gnm-sim", "vpr.backend": "vpr-sim"}),
    ("egonav+ (vpr-sim), map-poses", "egonav+", {}),
)
STAGES = ("localization", "prediction", "perception", "refinement", "planning")


def record(episodes: int, level: str, cache: str | None):
    """[(world, episode, observations)] of the first ``episodes`` published seeds of ``level``."""
    from egonav.bench.runner import EpisodeSpec, RunOptions, simulate

    options = RunOptions(cache_dir=cache, keep_trajectory=False)
    runs = []
    for seed in range(episodes):
        frames = []
        run = simulate(EpisodeSpec("egonav", level, seed), options, on_step=lambda obs, trace: frames.append(obs))
        runs.append((run.world, run.episode, frames))
    return runs


def replay(config, runs) -> tuple[list[float], dict[str, list[float]]]:
    """(wall time of every agent.step, each stage's times) of an agent of ``config`` on the recorded runs (ms)."""
    from egonav.agent import EgoNavAgent
    from egonav.sim.robot import RobotConfig

    robot = RobotConfig()
    agent = EgoNavAgent(config, robot.camera(), robot.mount(), control_period_s=1.0 / robot.control_rate_hz)
    totals, stages = [], {s: [] for s in STAGES}
    for world, episode, frames in runs:
        world.use_descriptors(agent.vpr)
        agent.reset(world.topomap, episode.goal_node)
        for obs in frames:
            start = time.perf_counter()
            _, trace = agent.step(obs)
            totals.append(1e3 * (time.perf_counter() - start))
            for stage, ms in trace.stage_ms.items():
                stages[stage].append(ms)
            if trace.done:
                agent.reset(world.topomap, episode.goal_node)
    return totals, stages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--level", default="medium")
    parser.add_argument("--cache", default=None, help="benchmark map cache folder (maps are collected otherwise)")
    parser.add_argument("--threads", type=int, default=1, help="inference threads (torch and onnxruntime)")
    args = parser.parse_args()
    from egonav.config import resolve_config
    from egonav.runtime import set_threads

    set_threads(args.threads)
    runs = record(args.episodes, args.level, args.cache)
    frames = sum(len(f) for _, _, f in runs)
    print(f"{frames} frames of {args.episodes} {args.level} episodes, {args.threads} inference thread(s); "
          "mean ms per step (median in brackets; a stage's mean is over the steps it ran)\n")
    print("| configuration | " + " | ".join(STAGES) + " | step |")
    print("|---|" + "---|" * (len(STAGES) + 1))
    for label, name, overrides in CONFIGS:
        config = resolve_config(name).with_overrides(overrides, "agent_speed").config
        totals, stages = replay(config, runs)
        cells = [f"{np.mean(v):.2f} ({np.median(v):.2f})" if v else "–" for v in (stages[s] for s in STAGES)]
        print(f"| {label} | " + " | ".join(cells) + f" | {np.mean(totals):.2f} ({np.median(totals):.2f}) |")


if __name__ == "__main__":
    main()
