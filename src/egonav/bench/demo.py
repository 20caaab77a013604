"""The main job: one scene, its map, one medium episode with the full system, results and figures."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from egonav.bench.report import write_reports
from egonav.bench.runner import EpisodeSpec, RunOptions, simulate
from egonav.config import HEADLINE_PRESET, require_implemented, resolve_config
from egonav.trace import STAGES
from egonav.viz.debug_panel import save_debug_panel
from egonav.viz.movie import save_gif
from egonav.viz.refinement_panel import save_refinement_panel
from egonav.viz.trajectory import save_trajectory_plot

__all__ = ["run_demo"]

DEMO_LEVEL, DEMO_SEED = "medium", 0
PANELS = 4
MOVIE_EVERY = 2  # every second camera frame goes into the GIF


def run_demo(out_dir: Path, preset_name: str | None = None, echo: Callable[[str], None] = print,
             predictor: str = "gnm-sim", config_file: Path | None = None, vpr: str = "default", viewer=None) -> dict:
    """Run the demo episode with a preset (default: the file's, else ``HEADLINE_PRESET``) and/or a configuration
    file on top; write figures and tables to ``out_dir``; return the episode's record. ``viewer``: a
    :class:`~egonav.viz.rerun_view.RerunViewer` that sees every step (the caller closes it)."""
    started = time.perf_counter()
    options = RunOptions(predictor=predictor, vpr=vpr, cache_dir=str(out_dir / "cache"))
    resolved = resolve_config(preset_name, config_file, default_preset=HEADLINE_PRESET)
    spec = EpisodeSpec(resolved.name, DEMO_LEVEL, DEMO_SEED, resolved.config)
    resolved = spec.resolved(options)
    require_implemented(resolved.config, f"the demo's configuration {resolved.name}")  # before the scene is built
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = options.robot
    echo(f"building the scene, collecting its map and running {resolved.name} (config {resolved.digest}) with "
         f"predictor {resolved.config.prediction.predictor}, descriptors {resolved.config.vpr.backend} (level {DEMO_LEVEL}, seed {DEMO_SEED}) ...")
    traces, frames, movie = [], [], []

    def collect(obs, trace) -> None:
        traces.append(trace)
        if trace.refinement is not None and trace.plan is not None:
            frames.append((len(traces) - 1, obs))
        if len(traces) % MOVIE_EVERY == 1:
            movie.append(obs.rgb)

    run = simulate(spec, options, on_step=collect, viewer=viewer)
    record, episode, world = run.record, run.episode, run.world
    echo(f"scene {episode.scene_name}: {world.topomap.num_nodes} map nodes; start node {episode.start_node} → goal "
         f"node {episode.goal_node}, geodesic {episode.geodesic_m:.1f} m, route on the map {episode.map_path_m:.1f} m")
    outcome = "success" if record["success"] else record["failure_cause"]
    save_trajectory_plot(out_dir / "trajectory.png", world.scene, world.free, world.topomap,
                         np.array(record["route"], dtype=int), np.array(record["trajectory"]),
                         np.array(record["collision_xy"]).reshape(-1, 2), np.array(episode.goal_xy),
                         f"{resolved.name} · {episode.scene_name} · {outcome}, SPL {record['spl']:.2f}",
                         failure_xy=record["failure_xy"])
    save_gif(out_dir / "episode.gif", movie, fps=robot.control_rate_hz / MOVIE_EVERY)
    for k, (index, frame) in enumerate(frames[:: max(1, len(frames) // PANELS)][:PANELS]):
        trace = traces[index]
        subgoal_rgb = world.topomap.views[world.topomap.views_of(trace.subgoal_node)[0]].rgb
        save_debug_panel(out_dir / f"step{k}_debug.png", frame.rgb, frame.depth, subgoal_rgb, robot.camera(),
                         robot.mount(), trace)
        save_refinement_panel(out_dir / f"step{k}_refinement.png", frame.rgb, trace.segmentation, trace.grid,
                              trace.refinement, f"t = {trace.time_s:.1f} s")
    write_reports([record], out_dir)
    verdict = "SUCCESS" if record["success"] else f"FAILURE, cause {record['failure_cause']}"
    echo(f"episode: {verdict} ({record['stop_reason']}); final distance "
         f"{record['final_distance_m']:.2f} m; driven {record['path_length_m']:.1f} m in {record['steps']} steps; "
         f"SR {100 * record['success']:.0f} %, SPL {100 * record['spl']:.1f} % "
         f"(success radius {options.success_radius_m:g} m)")
    echo("\nper-stage latency (mean ms per cycle, rendering excluded):")
    for s in STAGES:
        values = [t.stage_ms[s] for t in traces if s in t.stage_ms]
        if values:
            echo(f"  {s:13s} {np.mean(values):6.2f} ms  (median {np.median(values):.2f})")
    total = [sum(t.stage_ms.values()) for t in traces]
    echo(f"  {'agent step':13s} {np.mean(total):6.2f} ms  (median {np.median(total):.2f})")
    echo(f"\nwrote {out_dir}/trajectory.png, episode.gif, {min(PANELS, len(frames))} debug and refinement panels, "
         f"and the tables (tables.md) in {time.perf_counter() - started:.0f} s")
    return record
