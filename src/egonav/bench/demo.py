"""The main job: one scene, its map, one medium episode with the full system, results and figures."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from egonav.agent import STAGES, EgoNavAgent, make_predictor
from egonav.bench.report import write_reports
from egonav.bench.runner import RunOptions, find_episode
from egonav.config import preset
from egonav.perception.birdseye import birdseye_grid
from egonav.sim.env import NavigationEnv
from egonav.viz.debug_panel import save_debug_panel
from egonav.viz.movie import save_gif
from egonav.viz.refinement_panel import save_refinement_panel
from egonav.viz.trajectory import save_trajectory_plot
from egonav.vpr import make_backend

__all__ = ["run_demo"]

DEMO_LEVEL, DEMO_SEED = "medium", 0
PANELS = 4
MOVIE_EVERY = 2  # every second camera frame goes into the GIF


def run_demo(out_dir: Path, preset_name: str = "egonav", echo: Callable[[str], None] = print) -> dict:
    """Run the demo episode; write figures and tables to ``out_dir``; return the episode's record."""
    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    options = RunOptions(cache_dir=str(out_dir / "cache"))
    config = preset(preset_name)
    robot = options.robot
    backend = make_backend(config.vpr.backend)
    echo(f"building the scene and collecting its map (level {DEMO_LEVEL}, seed {DEMO_SEED}) ...")
    episode, world = find_episode(DEMO_LEVEL, DEMO_SEED, options, backend)
    echo(f"scene {episode.scene_name}: {world.topomap.num_nodes} map nodes; start node {episode.start_node} → goal "
         f"node {episode.goal_node}, geodesic {episode.geodesic_m:.1f} m, route on the map {episode.map_path_m:.1f} m")
    env = NavigationEnv(world.scene, episode, robot, renderer=world.renderer, free=world.free)
    dt = 1.0 / robot.control_rate_hz
    agent = EgoNavAgent(config, robot.camera(), robot.mount(), control_period_s=dt,
                        predictor=make_predictor(options.predictor, config, robot.camera()))
    agent.reset(world.topomap, episode.goal_node)
    obs = env.reset()
    limit = int(np.ceil((options.step_limit_factor * episode.geodesic_m / config.planner.speed_v0_mps + 20.0) / dt))
    trajectory, traces, frames, movie = [env.pose[:2].copy()], [], [], []
    stop_reason = "step limit"
    for _ in range(limit):
        command, trace = agent.step(obs)
        traces.append(trace)
        if len(traces) % MOVIE_EVERY == 1:
            movie.append(obs.rgb)
        if trace.refinement is not None and trace.plan is not None:
            frames.append((len(traces) - 1, obs))
        if trace.done:
            stop_reason = trace.stop_reason
            break
        obs, info = env.step(command)
        trajectory.append(env.pose[:2].copy())
        if info["collided"]:
            stop_reason = "collision"
            break
    final = env.info()
    success = stop_reason not in ("collision", "step limit") and not env.collisions \
        and final["euclidean_to_goal_m"] <= options.success_radius_m
    spl = float(success) * episode.map_path_m / max(final["path_length_m"], episode.map_path_m)
    stage_ms = {s: [t.stage_ms[s] for t in traces if s in t.stage_ms] for s in STAGES}
    record = {"preset": preset_name, "predictor": options.predictor, "level": DEMO_LEVEL, "seed": DEMO_SEED,
              "scene": episode.scene_name, "dynamic": False, "lighting_shift": False, "success": success, "spl": spl,
              "success_radius_m": options.success_radius_m, "path_length_m": final["path_length_m"],
              "geodesic_m": episode.geodesic_m, "map_path_m": episode.map_path_m,
              "final_distance_m": final["euclidean_to_goal_m"], "collisions": len(env.collisions),
              "steps": len(traces), "stop_reason": stop_reason,
              "recoveries": sum(1 for a, b in zip(traces, traces[1:]) if a.phase == "tracking" and b.phase == "backtracking"),
              "stage_ms": {s: float(np.mean(v)) if v else None for s, v in stage_ms.items()}}
    route = agent.tracker.path if agent.tracker is not None else np.array([episode.start_node, episode.goal_node])
    save_trajectory_plot(out_dir / "trajectory.png", world.scene, world.free, world.topomap, route,
                         np.array(trajectory), np.array([c.xy for c in env.collisions]).reshape(-1, 2),
                         np.array(episode.goal_xy),
                         f"{preset_name} · {episode.scene_name} · {'success' if success else stop_reason}, SPL {spl:.2f}")
    save_gif(out_dir / "episode.gif", movie, fps=robot.control_rate_hz / MOVIE_EVERY)
    for k, (index, frame) in enumerate(frames[:: max(1, len(frames) // PANELS)][:PANELS]):
        trace = traces[index]
        subgoal_rgb = world.topomap.views[world.topomap.views_of(trace.subgoal_node)[0]].rgb
        save_debug_panel(out_dir / f"step{k}_debug.png", frame.rgb, frame.depth, subgoal_rgb, robot.camera(),
                         robot.mount(), trace)
        segmentation = agent.segmenter.segment(frame.rgb, frame.depth)
        grid = birdseye_grid(segmentation, frame.depth, robot.camera(), robot.mount(), config.perception)
        save_refinement_panel(out_dir / f"step{k}_refinement.png", frame.rgb, segmentation, grid, trace.refinement,
                              f"t = {trace.time_s:.1f} s")
    write_reports([record], out_dir)
    echo(f"episode: {'SUCCESS' if success else 'FAILURE'} ({stop_reason}); final distance "
         f"{final['euclidean_to_goal_m']:.2f} m; driven {final['path_length_m']:.1f} m in {len(traces)} steps; "
         f"SR {100 * success:.0f} %, SPL {100 * spl:.1f} % (success radius {options.success_radius_m:g} m)")
    echo("\nper-stage latency (mean ms per cycle, rendering excluded):")
    for s in STAGES:
        if stage_ms[s]:
            echo(f"  {s:13s} {np.mean(stage_ms[s]):6.2f} ms  (median {np.median(stage_ms[s]):.2f})")
    total = [sum(t.stage_ms.values()) for t in traces]
    echo(f"  {'agent step':13s} {np.mean(total):6.2f} ms  (median {np.median(total):.2f})")
    echo(f"\nwrote {out_dir}/trajectory.png, episode.gif, {min(PANELS, len(frames))} debug and refinement panels, and the tables "
         f"(tables.md) in {time.perf_counter() - started:.0f} s")
    return record
