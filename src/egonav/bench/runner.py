"""The episode runner: agents on simulator episodes, results appended as JSON lines, resumable, parallel.

An episode ends when the agent stops (goal reached, stuck, recovery failed), at the first collision, or
at the step limit: ``step_limit_factor`` × (the time to drive the geodesic distance at V0) + 20 s.
Success: the agent stopped of its own accord within the success radius (Euclidean, 1.0 m by default)
of the goal with no collision. SPL = S · ℓ / max(p, ℓ), ℓ the Dijkstra length of the route on the
topological graph, p the driven length.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from egonav.agent import STAGES, EgoNavAgent, StepTrace, make_predictor
from egonav.bench.world import World, load_world
from egonav.config import preset
from egonav.observation import Observation
from egonav.sim.env import NavigationEnv
from egonav.sim.episodes import EVAL_SCENES, Episode, sample_episode, scene_order
from egonav.sim.render import Lighting
from egonav.sim.robot import RobotConfig
from egonav.vpr import make_backend

__all__ = ["EpisodeRun", "EpisodeSpec", "RunOptions", "episode_key", "read_results", "run_benchmark", "run_episode",
           "simulate"]

DYNAMIC_PEOPLE = 2


@dataclass(frozen=True)
class EpisodeSpec:
    preset: str
    level: str
    seed: int


@dataclass(frozen=True)
class RunOptions:
    predictor: str = "default"
    success_radius_m: float = 1.0
    dynamic: bool = False
    lighting_shift: bool = False
    step_limit_factor: float = 3.0
    cache_dir: str | None = None
    keep_trajectory: bool = True
    robot: RobotConfig = field(default_factory=RobotConfig)


def episode_key(record: dict) -> tuple:
    return (record["preset"], record["predictor"], record["level"], record["seed"], record["dynamic"],
            record["lighting_shift"])


_WORLDS: dict[tuple, World] = {}


def _world(family: str, seed: int, options: RunOptions, backend) -> World:
    key = (family, seed, options.dynamic, options.robot, options.cache_dir)
    if key not in _WORLDS:
        cache = Path(options.cache_dir) if options.cache_dir else None
        _WORLDS[key] = load_world(family, seed, options.robot, backend, cache,
                                  num_people=DYNAMIC_PEOPLE if options.dynamic else 0)
    return _WORLDS[key]


def find_episode(level: str, seed: int, options: RunOptions, backend) -> tuple[Episode, World]:
    """The episode (level, seed): the first evaluation scene, in the seed's order, with such a route."""
    for family, scene_seed in scene_order(level, seed, EVAL_SCENES):
        world = _world(family, scene_seed, options, backend)
        episode = sample_episode(level, seed, family, scene_seed, world.topomap, world.free,
                                 dynamic_people=DYNAMIC_PEOPLE if options.dynamic else 0)
        if episode is not None:
            return episode, world
    raise ValueError(f"no evaluation scene has a {level} route for seed {seed}")


@dataclass(eq=False)
class EpisodeRun:
    """A finished episode: its JSON record and the objects behind it (for figures)."""

    record: dict
    episode: Episode
    world: World
    agent: EgoNavAgent


def run_episode(spec: EpisodeSpec, options: RunOptions) -> dict:
    """Run one episode and return its result record (JSON-serialisable)."""
    return simulate(spec, options).record


def simulate(spec: EpisodeSpec, options: RunOptions,
             on_step: Callable[[Observation, StepTrace], None] | None = None) -> EpisodeRun:
    """Run one episode, calling ``on_step(observation, trace)`` after every agent step."""
    config = preset(spec.preset)
    robot = options.robot
    backend = make_backend(config.vpr.backend, config.vpr.checkpoint)
    episode, world = find_episode(spec.level, spec.seed, options, backend)
    env = NavigationEnv(world.scene, episode, robot, renderer=world.renderer, free=world.free,
                        lighting=Lighting.shifted() if options.lighting_shift else Lighting())
    dt = 1.0 / robot.control_rate_hz
    agent = EgoNavAgent(config, robot.camera(), robot.mount(), control_period_s=dt,
                        predictor=make_predictor(options.predictor, config, robot.camera()))
    agent.reset(world.topomap, episode.goal_node)
    limit = int(math.ceil((options.step_limit_factor * episode.geodesic_m / config.planner.speed_v0_mps + 20.0) / dt))
    obs = env.reset()
    stage_ms: dict[str, list[float]] = {s: [] for s in STAGES}
    trajectory = [env.pose[:2].round(3).tolist()]
    stop_reason, recoveries, steps, info = "step limit", 0, 0, env.info()
    previous_phase = "tracking"
    for steps in range(1, limit + 1):
        command, trace = agent.step(obs)
        if on_step is not None:
            on_step(obs, trace)
        for stage, ms in trace.stage_ms.items():
            stage_ms[stage].append(ms)
        if trace.phase == "backtracking" and previous_phase == "tracking":
            recoveries += 1
        previous_phase = trace.phase
        if trace.done:
            stop_reason = trace.stop_reason
            break
        obs, info = env.step(command)
        trajectory.append(env.pose[:2].round(3).tolist())
        if info["collided"]:
            stop_reason = "collision"
            break
    final = env.info()
    stopped = stop_reason not in ("collision", "step limit")
    success = bool(stopped and final["euclidean_to_goal_m"] <= options.success_radius_m and not env.collisions)
    path_length = final["path_length_m"]
    spl = float(success) * episode.map_path_m / max(path_length, episode.map_path_m)
    record = {
        "preset": spec.preset, "predictor": options.predictor, "level": spec.level, "seed": spec.seed,
        "scene": episode.scene_name, "dynamic": options.dynamic, "lighting_shift": options.lighting_shift,
        "success": success, "spl": spl, "success_radius_m": options.success_radius_m,
        "path_length_m": path_length, "geodesic_m": episode.geodesic_m, "map_path_m": episode.map_path_m,
        "final_distance_m": final["euclidean_to_goal_m"], "collisions": len(env.collisions), "steps": steps,
        "stop_reason": stop_reason, "recoveries": recoveries,
        "stage_ms": {s: float(np.mean(v)) if v else None for s, v in stage_ms.items()},
        "start_node": episode.start_node, "goal_node": episode.goal_node,
    }
    if options.keep_trajectory:
        record["trajectory"] = trajectory
        record["collision_xy"] = [list(c.xy) for c in env.collisions]
        record["route"] = agent.tracker.path.tolist() if agent.tracker is not None else []
    return EpisodeRun(record, episode, world, agent)


def read_results(path: Path) -> list[dict]:
    """Records of a results file; a truncated last line (an interrupted write) is skipped."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def _worker(args: tuple[EpisodeSpec, RunOptions]) -> dict:
    spec, options = args
    return run_episode(spec, options)


def _init_worker() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def run_benchmark(specs: list[EpisodeSpec], options: RunOptions, out_file: Path, *, workers: int = 1,
                  resume: bool = False, progress: bool = True) -> list[dict]:
    """Run every episode not yet in ``out_file`` (with ``resume``), appending each result as it finishes."""
    out_file.parent.mkdir(parents=True, exist_ok=True)
    done = {episode_key(r) for r in read_results(out_file)} if resume else set()
    if not resume and out_file.exists():
        raise FileExistsError(f"{out_file} exists: pass --resume to continue it, or choose another --out")
    todo = [s for s in specs if (s.preset, options.predictor, s.level, s.seed, options.dynamic,
                                 options.lighting_shift) not in done]
    results: list[dict] = []
    from tqdm import tqdm

    bar = tqdm(total=len(todo), disable=not progress, unit="episode")
    with open(out_file, "a") as f:
        def store(record: dict) -> None:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
            results.append(record)
            sr = np.mean([r["success"] for r in results])
            spl = np.mean([r["spl"] for r in results])
            bar.set_postfix_str(f"SR {sr:.2f} SPL {spl:.2f}")
            bar.update(1)

        if workers <= 1:
            _init_worker()
            for spec in todo:
                store(run_episode(spec, options))
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker) as pool:
                for record in pool.imap_unordered(_worker, [(s, options) for s in todo]):
                    store(record)
    bar.close()
    return results
