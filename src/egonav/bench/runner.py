"""The episode runner: agents on simulator episodes, results appended as JSON lines, resumable, parallel.

An episode ends when the agent stops (goal reached, stuck, recovery failed), at the first collision, or
at the step limit: ``step_limit_factor`` × (the time to drive the geodesic distance at V0) + 20 s.
Success: the agent stopped of its own accord within the success radius (Euclidean, 1.0 m by default)
of the goal with no collision. SPL = S · ℓ / max(p, ℓ), ℓ the Dijkstra length of the route on the
topological graph, p the driven length.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from egonav.agent import EgoNavAgent
from egonav.bench.attribution import attribute_failure
from egonav.bench.executors import Executor, LocalExecutor, init_worker
from egonav.bench.metrics import is_success, spl
from egonav.bench.oracles import ORACLES, LocalizationOracle, Truth, WaypointOracle
from egonav.bench.report import episode_key
from egonav.bench.world import MAP_SOURCES, World, load_world
from egonav.config import AgentConfig, ResolvedConfig, config_digest, resolve_config
from egonav.observation import Observation
from egonav.prediction import predictor_overrides
from egonav.sim.camera_effects import CameraEffects
from egonav.sim.env import NavigationEnv
from egonav.sim.episodes import EVAL_SCENES, TUNING_SCENES, Episode, sample_episode, scene_order
from egonav.sim.odometry import OdometryNoise
from egonav.sim.render import Lighting
from egonav.sim.robot import RobotConfig
from egonav.trace import STAGES, Phase, StepTrace
from egonav.vpr import vpr_overrides
from egonav.vpr.base import DescriptorBackend

__all__ = ["EpisodeRun", "EpisodeSpec", "RunOptions", "episode_key", "episode_seeds", "episode_specs", "lost_record",
           "read_results", "run_benchmark", "run_episode", "simulate"]

SCENE_SETS = {"eval": EVAL_SCENES, "tuning": TUNING_SCENES}
"""Where episodes are drawn: the published evaluation scenes, or the held-out scenes to tune parameters on."""
RECOVERING = (Phase.BACKTRACKING, Phase.RELOCALIZING)


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of one configuration: ``preset`` names it in records and tables (a preset's name, or a
    configuration file's); ``config`` is the configuration itself (None: the preset of that name)."""

    preset: str
    level: str
    seed: int
    config: AgentConfig | None = None

    def resolved(self, options: RunOptions) -> ResolvedConfig:
        """The configuration the episode runs, with the options' ``--predictor`` and ``--vpr`` on top."""
        base = ResolvedConfig(self.config, self.preset, {}) if self.config is not None else resolve_config(self.preset)
        return (base.with_overrides(predictor_overrides(options.predictor), "--predictor")
                .with_overrides(vpr_overrides(options.vpr), "--vpr"))


@dataclass(frozen=True)
class RunOptions:
    predictor: str = "default"
    vpr: str = "default"
    success_radius_m: float = 1.0
    people: int = 0
    lighting_shift: bool = False
    camera_effects: bool = False
    step_limit_factor: float = 3.0
    cache_dir: str | None = None
    keep_trajectory: bool = True
    robot: RobotConfig = field(default_factory=RobotConfig)
    oracle: str | None = None
    odometry_noise: float | None = 1.0
    scenes: str = "eval"
    map_source: str = "collected"

    @property
    def dynamic(self) -> bool:
        """Whether people walk in the episodes."""
        return self.people > 0

    def __post_init__(self) -> None:
        if self.people < 0:
            raise ValueError(f"the number of people must be ≥ 0, got {self.people}")
        if self.map_source not in MAP_SOURCES:
            raise ValueError(f"unknown map source {self.map_source!r}; allowed: {', '.join(MAP_SOURCES)}")
        if self.scenes not in SCENE_SETS:
            raise ValueError(f"unknown scene set {self.scenes!r}; allowed: {', '.join(SCENE_SETS)}")
        if self.oracle is not None and self.oracle not in ORACLES:
            raise ValueError(f"unknown oracle {self.oracle!r}; allowed: {', '.join(ORACLES)} (diagnostics only)")
        if self.odometry_noise is not None:
            OdometryNoise(multiplier=self.odometry_noise)  # a negative or huge multiplier fails here
        if not self.success_radius_m > 0:
            raise ValueError(f"the success radius must be > 0 m, got {self.success_radius_m}")
        predictor_overrides(self.predictor)  # an unknown predictor fails here, before any episode
        vpr_overrides(self.vpr)  # and so does an unknown descriptor backend


def episode_seeds(levels: list[str], episodes: int, seeds: list[int] | None = None) -> list[tuple[str, int]]:
    """(level, seed) of every episode a configuration runs: the first ``episodes`` seeds of ``seeds`` (default: the
    published list) at each level."""
    from egonav.sim.episodes import LEVELS, PUBLISHED_SEEDS

    if not levels:
        raise ValueError("a benchmark needs at least one level")
    for level in levels:
        if level not in LEVELS:
            raise ValueError(f"unknown level {level!r}; allowed: {', '.join(LEVELS)}")
    if seeds is not None and len(set(seeds)) != len(seeds):
        raise ValueError(f"duplicate episode seeds in {seeds}")
    if len(set(levels)) != len(levels):
        raise ValueError("each level may be given once")
    return [(level, seed) for level in levels for seed in (seeds or list(PUBLISHED_SEEDS[level]))[:episodes]]


def episode_specs(presets: list[str | None], levels: list[str], episodes: int, seeds: list[int] | None = None,
                  config_file: str | Path | None = None) -> list[EpisodeSpec]:
    """Every (configuration, level, seed) of a benchmark: each preset (None: the file's own base) with the
    configuration file on top, at :func:`episode_seeds`."""
    if not presets:
        raise ValueError("a benchmark needs at least one preset (or --config)")
    if len(set(presets)) != len(presets):
        raise ValueError("each preset may be given once")
    episodes_of_each = episode_seeds(levels, episodes, seeds)
    specs = []
    for name in presets:
        resolved = resolve_config(name, config_file)
        specs += [EpisodeSpec(resolved.name, level, seed, resolved.config) for level, seed in episodes_of_each]
    return specs


def _option_fields(options: RunOptions) -> dict:
    """What of the run options every record carries (and its resume key reads)."""
    return {"oracle": options.oracle, "predictor": options.predictor, "vpr": options.vpr, "dynamic": options.dynamic,
            "people": options.people, "lighting_shift": options.lighting_shift, "camera_effects": options.camera_effects,
            "odometry_noise": options.odometry_noise, "scenes": options.scenes, "map_source": options.map_source}


_WORLDS: dict[tuple, World] = {}
_AGENTS: dict[tuple, tuple[EgoNavAgent, Truth]] = {}


def process_agent(config: AgentConfig, robot: RobotConfig, oracle: str | None = None) -> tuple[EgoNavAgent, Truth]:
    """This process's agent of ``config`` (with the diagnostic ``oracle`` in place of a stage) and the truth
    its oracle reads: built (weights loaded) once, reset for every episode. With the localization oracle
    recovery never starts: the match is right by construction, so a goal view that does not register means
    the registration failed, and the agent stops there ("goal reached (not registered)")."""
    if oracle == "localization":
        config = dataclasses.replace(config, localization=dataclasses.replace(config.localization, recovery=False))
    key = (config_digest(config), robot, oracle)
    if key not in _AGENTS:
        truth = Truth()
        stages = {"tracker_factory": functools.partial(LocalizationOracle, truth=truth)} if oracle == "localization" \
            else {"predictor": WaypointOracle(truth)} if oracle == "waypoint" else {}
        agent = EgoNavAgent(config, robot.camera(), robot.mount(), control_period_s=1.0 / robot.control_rate_hz,
                            **stages)
        _AGENTS[key] = (agent, truth)
    return _AGENTS[key]


def _world(family: str, seed: int, options: RunOptions, backend: DescriptorBackend) -> World:
    key = (family, seed, options.people, options.robot, options.cache_dir, options.map_source)
    if key not in _WORLDS:
        cache = Path(options.cache_dir) if options.cache_dir else None
        _WORLDS[key] = load_world(family, seed, options.robot, backend, cache,
                                  num_people=options.people, map_source=options.map_source)
    _WORLDS[key].use_descriptors(backend)  # configurations with other backends share the world
    return _WORLDS[key]


def find_episode(level: str, seed: int, options: RunOptions, backend: DescriptorBackend) -> tuple[Episode, World]:
    """The episode (level, seed): the first scene of the options' set, in the seed's order, with such a route."""
    for family, scene_seed in scene_order(level, seed, SCENE_SETS[options.scenes]):
        world = _world(family, scene_seed, options, backend)
        episode = sample_episode(level, seed, family, scene_seed, world.topomap, world.free,
                                 dynamic_people=options.people)
        if episode is not None:
            return episode, world
    raise ValueError(f"no {options.scenes} scene has a {level} route for seed {seed}")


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
             on_step: Callable[[Observation, StepTrace], None] | None = None, *, viewer=None,
             world_episode: tuple[World, Episode] | None = None) -> EpisodeRun:
    """Run one episode, calling ``on_step(observation, trace)`` after every agent step.

    ``viewer``: a :class:`~egonav.viz.rerun_view.RerunViewer` (or anything with its ``start_episode`` and
    ``log_step``) that sees every step. ``world_episode``: run this world and episode (a user's map, a
    custom start and goal) instead of the benchmark's episode (spec.level, spec.seed)."""
    resolved = spec.resolved(options)
    config, robot = resolved.config, options.robot
    setup_start = time.perf_counter()
    agent, truth = process_agent(config, robot, options.oracle)
    if world_episode is None:
        episode, world = find_episode(spec.level, spec.seed, options, agent.vpr)
    else:
        world, episode = world_episode
        world.use_descriptors(agent.vpr)
    truth.free, truth.topomap = world.free, world.topomap
    env = NavigationEnv(world.scene, episode, robot, renderer=world.renderer, free=world.free,
                        lighting=Lighting.shifted() if options.lighting_shift else Lighting(),
                        effects=CameraEffects() if options.camera_effects else None,
                        odometry=None if options.odometry_noise is None else OdometryNoise(multiplier=options.odometry_noise),
                        labels=getattr(agent.segmenter, "needs_labels", False))
    dt = agent.dt
    # the localization oracle also knows where the robot starts; otherwise the agent localizes itself
    start = int(np.argmin(np.linalg.norm(world.topomap.poses[:, :2] - np.asarray(episode.start_pose[:2]), axis=1))) \
        if options.oracle == "localization" else None
    agent.reset(world.topomap, episode.goal_node, start_node=start)
    limit = int(math.ceil((options.step_limit_factor * episode.geodesic_m / config.planner.speed_v0_mps + 20.0) / dt))
    obs = env.reset()
    if viewer is not None:
        viewer.start_episode(world.topomap, episode.goal_node)
    setup_s = time.perf_counter() - setup_start
    stage_ms: dict[str, list[float]] = {s: [] for s in STAGES}
    trajectory = [env.pose[:2].round(3).tolist()]
    stop_reason, steps, info = "step limit", 0, env.info()
    recoveries = recovered = 0
    match_errors: list[int] = []
    geodesic = [info["distance_to_goal_m"]]
    previous_phase = Phase.TRACKING
    for steps in range(1, limit + 1):
        truth.pose = env.pose.copy()
        command, trace = agent.step(obs)
        if on_step is not None:
            on_step(obs, trace)
        if viewer is not None:
            subgoal = None if trace.subgoal_node is None else world.topomap.views[
                world.topomap.views_of(trace.subgoal_node)[0]].rgb
            viewer.log_step(obs, trace, subgoal_rgb=subgoal, true_pose=env.pose,
                            route=agent.tracker.path if agent.tracker is not None else None)
        for stage, ms in trace.stage_ms.items():
            stage_ms[stage].append(ms)
        if trace.phase in RECOVERING and previous_phase is Phase.TRACKING:
            recoveries += 1
        if trace.phase is Phase.TRACKING and previous_phase in RECOVERING:
            recovered += 1
        if trace.phase is Phase.TRACKING and trace.track is not None:
            match_errors.append(_match_error(trace.track.m, agent.tracker.path, world.topomap, env.pose))
        previous_phase = trace.phase
        if trace.done:
            stop_reason = trace.stop_reason
            break
        obs, info = env.step(command)
        trajectory.append(env.pose[:2].round(3).tolist())
        geodesic.append(info["distance_to_goal_m"])
        if info["collided"]:
            stop_reason = "collision"
            break
    final = env.info()
    stopped = stop_reason not in ("collision", "step limit")
    success = is_success(stopped, final["euclidean_to_goal_m"], len(env.collisions), options.success_radius_m)
    path_length = final["path_length_m"]
    failure = None if success else attribute_failure(
        stop_reason=stop_reason, collision_kinds=[c.kind for c in env.collisions],
        collision_xy=[c.xy for c in env.collisions], trajectory=np.array(trajectory), geodesic_to_goal_m=np.array(geodesic),
        route_xy=world.topomap.poses[world.topomap.shortest_path(episode.start_node, episode.goal_node), :2],
        final_distance_m=final["euclidean_to_goal_m"], success_radius_m=options.success_radius_m, control_period_s=dt)
    record = {
        "preset": spec.preset, "config_hash": resolved.digest, **_option_fields(options),
        "level": spec.level, "seed": spec.seed, "scene": episode.scene_name, "success": success, "spl": spl(success, episode.map_path_m, path_length), "success_radius_m": options.success_radius_m,
        "path_length_m": path_length, "geodesic_m": episode.geodesic_m, "map_path_m": episode.map_path_m,
        "final_distance_m": final["euclidean_to_goal_m"], "collisions": len(env.collisions), "steps": steps,
        "stop_reason": stop_reason, "recoveries": recoveries, "recoveries_succeeded": recovered,
        "match_error_nodes": float(np.mean(match_errors)) if match_errors else None,
        "stage_ms": {s: float(np.mean(v)) if v else None for s, v in stage_ms.items()},
        "setup_s": round(setup_s, 4),
        "start_node": episode.start_node, "goal_node": episode.goal_node,
        "failure_cause": None if failure is None else failure.cause,
        "failure_xy": None if failure is None else list(failure.where_xy),
    }
    if options.keep_trajectory:
        record["trajectory"] = trajectory
        record["collision_xy"] = [list(c.xy) for c in env.collisions]
        record["route"] = agent.tracker.path.tolist() if agent.tracker is not None else []
    return EpisodeRun(record, episode, world, agent)


def _match_error(m: int, path: np.ndarray, topomap, pose: np.ndarray) -> int:
    """|m − the index of Γ's node nearest to the true position| (nodes)."""
    return abs(m - int(np.argmin(np.linalg.norm(topomap.poses[path, :2] - pose[:2], axis=1))))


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


def lost_record(spec: EpisodeSpec, options: RunOptions, reason: str) -> dict:
    """The record of an episode that no worker finished: its key fields and ``lost`` (why). Tables leave it out and
    ``--resume`` runs the episode again."""
    return {"preset": spec.preset, "config_hash": spec.resolved(options).digest, **_option_fields(options),
            "level": spec.level, "seed": spec.seed, "lost": reason}


def run_benchmark(specs: list[EpisodeSpec], options: RunOptions, out_file: Path, *, workers: int = 1,
                  threads: int = 1, resume: bool = False, progress: bool = True, viewer=None,
                  executor: Executor | None = None) -> list[dict]:
    """Run every episode not yet in ``out_file`` (with ``resume``; lost episodes count as not yet run) on
    ``executor`` (default: ``workers`` local processes of ``threads`` inference threads each), appending each result
    as it comes back; this process is the only writer. It builds every configuration once first, to check it, with
    ``threads`` threads. ``viewer`` (see :func:`simulate`) shows a run of one episode, in this process."""
    if viewer is not None and len(specs) != 1:
        raise ValueError(f"the viewer shows one episode; this run has {len(specs)} (choose one preset, one level "
                         "and --episodes 1 or one --seeds value)")
    out_file.parent.mkdir(parents=True, exist_ok=True)
    done = {episode_key(r) for r in read_results(out_file) if "lost" not in r} if resume else set()
    if not resume and out_file.exists():
        raise FileExistsError(f"{out_file} exists: pass --resume to continue it, or choose another --out")
    todo, configs = [], {}
    for spec in specs:
        resolved = spec.resolved(options)
        key = episode_key({"preset": spec.preset, "config_hash": resolved.digest, "level": spec.level,
                           "seed": spec.seed, **_option_fields(options)})
        if key not in done:
            todo.append(spec)
            configs[resolved.digest] = resolved.config
    init_worker(threads)
    for config in configs.values():  # a backend that cannot be built fails here, before any worker starts
        process_agent(config, options.robot, options.oracle)
    if viewer is not None or executor is None:
        executor = LocalExecutor(1 if viewer is not None else workers, threads)
    results: list[dict] = []
    from tqdm import tqdm

    bar = tqdm(total=len(todo), disable=not progress, unit="episode")
    sink: list = []  # the results file, opened with the first record (a run that fails before one leaves none)

    def store(record: dict) -> None:
        if not sink:
            sink.append(open(out_file, "a"))
        f = sink[0]
        f.write(json.dumps(record) + "\n")
        f.flush()
        os.fsync(f.fileno())
        results.append(record)
        finished = [r for r in results if "lost" not in r]
        lost = len(results) - len(finished)
        bar.set_postfix_str((f"SR {np.mean([r['success'] for r in finished]):.2f} "
                             f"SPL {np.mean([r['spl'] for r in finished]):.2f}" if finished else "")
                            + (f" lost {lost}" if lost else ""))
        bar.update(1)

    task = run_episode if viewer is None else lambda spec, opts: simulate(spec, opts, viewer=viewer).record
    try:
        for outcome in executor.run(task, todo, options):
            store(outcome.record if outcome.record is not None
                  else lost_record(todo[outcome.index], options, outcome.lost or "lost"))
    finally:
        for f in sink:
            f.close()
    bar.close()
    return results
