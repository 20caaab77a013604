"""The agent step by stage, one inference thread, on the same recorded simulator observations for every configuration.

Usage: MUJOCO_GL=egl python benchmarks/agent_speed.py [--episodes 2] [--level medium] [--cache DIR] [--threads 1]
(PYTHONPATH=OTHER/src measures another checkout on the same frames: a before/after)

Drives ``--episodes`` published episodes of the `egonav` preset (map-poses, HOG) in the simulator, keeps every
observation, then replays them open-loop to an agent of each configuration below (rendering excluded: only
``agent.step`` is timed; each configuration ``--repeats`` times, the fastest replay kept). The same frames go
to every configuration, so their stage times compare directly; "step with every stage" is the mean over the
steps that ran all five stages (the others are recovery or in-place turns, which skip some). An agent that
stops (goal reached, lost) is reset and goes on with the next frame.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

CONFIGS = (
    ("egonav, map-poses", "egonav", {}),
    ("egonav, map-poses, current frame only (planner.memory_s 0)", "egonav", {"planner.memory_s": 0.0}),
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


def replay(agent, runs) -> tuple[list[float], list[float], dict[str, list[float]]]:
    """(wall time of every agent.step, of the steps that ran every stage, each stage's times) of ``agent``
    on the recorded runs (ms)."""
    totals, full, stages = [], [], {s: [] for s in STAGES}
    for world, episode, frames in runs:
        world.use_descriptors(agent.vpr)
        agent.reset(world.topomap, episode.goal_node)
        for obs in frames:
            start = time.perf_counter()
            _, trace = agent.step(obs)
            totals.append(1e3 * (time.perf_counter() - start))
            for stage, ms in trace.stage_ms.items():
                stages[stage].append(ms)
            if len(trace.stage_ms) == len(STAGES):
                full.append(totals[-1])
            if trace.done:
                agent.reset(world.topomap, episode.goal_node)
    return totals, full, stages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--level", default="medium")
    parser.add_argument("--cache", default=None, help="benchmark map cache folder (maps are collected otherwise)")
    parser.add_argument("--threads", type=int, default=1, help="inference threads (torch and onnxruntime)")
    parser.add_argument("--repeats", type=int, default=3, help="replays per configuration; the fastest is kept "
                        "(the least disturbed by other load)")
    args = parser.parse_args()
    from egonav.agent import EgoNavAgent
    from egonav.config import resolve_config
    from egonav.sim.robot import RobotConfig

    try:
        from egonav.runtime import set_threads
    except ImportError:  # an egonav before the runtime module: torch's own setting
        import torch

        set_threads = torch.set_num_threads
    set_threads(args.threads)
    runs = record(args.episodes, args.level, args.cache)
    frames = sum(len(f) for _, _, f in runs)
    print(f"{frames} frames of {args.episodes} {args.level} episodes, {args.threads} inference thread(s); "
          "mean ms per step (median in brackets; a stage's mean is over the steps it ran)\n")
    print("| configuration | " + " | ".join(STAGES) + " | step with every stage | any step |")
    print("|---|" + "---|" * (len(STAGES) + 2))
    robot = RobotConfig()
    for label, name, overrides in CONFIGS:
        try:
            config = resolve_config(name).with_overrides(overrides, "agent_speed").config
        except ValueError as err:  # an egonav without that setting (--src of an older checkout)
            print(f"| {label} | not in this egonav: {str(err).splitlines()[0][:60]} |")
            continue
        agent = EgoNavAgent(config, robot.camera(), robot.mount(), control_period_s=1.0 / robot.control_rate_hz)
        totals, full, stages = min((replay(agent, runs) for _ in range(args.repeats)), key=lambda r: np.mean(r[0]))
        cells = [f"{np.mean(v):.2f} ({np.median(v):.2f})" if v else "–" for v in (stages[s] for s in STAGES)]
        print(f"| {label} | " + " | ".join(cells) + f" | {np.mean(full):.2f} ({np.median(full):.2f}), n={len(full)} "
              f"| {np.mean(totals):.2f} ({np.median(totals):.2f}) |", flush=True)


if __name__ == "__main__":
    main()
