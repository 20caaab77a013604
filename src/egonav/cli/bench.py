"""``egonav bench``, ``report`` and ``demo``: simulator episodes, their tables and the main job."""

from __future__ import annotations

from pathlib import Path

import click

from egonav.cli._common import csv_list, make_viewer, path_option, viewer_options
from egonav.cli.config import config_options
from egonav.config import HEADLINE_PRESET
from egonav.files import require_writable

__all__ = ["bench", "demo", "navigate", "report"]

DEFAULT_PRESETS = ("placenav", "placenav-falco", "egonav")
_PREDICTOR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a predictor of "
                   "egonav.prediction.PREDICTORS (map-poses, gnm-sim, gnm:PATH, gnm-onnx:PATH, vint:PATH, nomad:PATH, …)")
_VPR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a descriptor backend of "
             "egonav.vpr.DESCRIPTORS (hog, thumbnail, vpr-sim, mixvpr:PATH, …)")


@click.command("bench")
@click.option("--presets", default=None, help="Comma-separated presets [default: placenav,placenav-falco,egonav; "
              "with --config: the file's configuration alone].")
@path_option("--config", "config_file", default=None, dir_okay=False,
             help="A YAML configuration to run (on each of --presets when given, else on its own base).")
@click.option("--levels", default="short,medium,long", show_default=True, help="Comma-separated distance levels.")
@click.option("--episodes", type=click.IntRange(min=1), default=30, show_default=True,
              help="Episodes per level: the first N seeds of the list.")
@click.option("--seeds", default=None, help="Comma-separated episode seeds (default: the published list 0..29).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="Inference threads per worker (torch and onnxruntime); workers × threads should not exceed the cores.")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--resume", is_flag=True, help="Skip the episodes already in OUT/results.jsonl.")
@click.option("--dynamic", is_flag=True, help="Two people cross the route (the same as --people 2).")
@click.option("--people", type=click.IntRange(min=0), default=None,
              help="People crossing the route in every episode (0, 2, 4, 8, …; social-force walkers).")
@click.option("--lighting-shift", is_flag=True, help="Navigate under the shifted lighting (maps keep the default).")
@click.option("--camera-effects", is_flag=True,
              help="Add a real RGB-D camera's exposure drift, noise, motion blur, depth noise and edge holes.")
@click.option("--odometry-noise", default="1", show_default=True,
              help="Wheel odometry in every observation, its errors times this (0: perfect; off: no odometry).")
@click.option("--scenes", type=click.Choice(["eval", "tuning"]), default="eval", show_default=True,
              help="Episodes in the twelve evaluation scenes, or in the five held-out scenes to tune parameters on.")
@click.option("--predictor", default="default", show_default=True, help=_PREDICTOR_HELP)
@click.option("--vpr", default="default", show_default=True, help=_VPR_HELP)
@click.option("--map-source", type=click.Choice(["collected", "ros1", "sqlite3", "mcap"]), default="collected",
              show_default=True, help="Build each scene's map from its tour directly, or from the tour recorded as "
                                      "a ROS bag of that storage (docs/robot.md).")
@click.option("--success-radius", type=float, default=1.0, show_default=True, help="Success radius (m).")
@click.option("--oracle", type=click.Choice(["localization", "waypoint"]), default=None,
              help="Diagnostic only: ground truth in place of the localization (start node, nearest node of Γ, "
                   "true heading, no recovery) or of the predictor (1 m ahead on the geodesic to the subgoal); "
                   "recorded per episode.")
@viewer_options
def bench(presets: str | None, config_file: Path | None, levels: str, episodes: int, seeds: str | None, workers: int,
          threads: int, out_dir: Path, resume: bool, dynamic: bool, people: int | None, lighting_shift: bool, camera_effects: bool,
          odometry_noise: str, scenes: str, predictor: str, vpr: str, map_source: str, success_radius: float,
          oracle: str | None, viewer: str | None, save_rrd: Path | None) -> None:
    """Run configurations on simulator episodes; one JSON line per episode in OUT/results.jsonl, then the tables."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import RunOptions, episode_specs, read_results, run_benchmark
    from egonav.sim.episodes import DYNAMIC_PEOPLE

    if presets is not None and not csv_list(presets):
        raise click.BadParameter("expected comma-separated preset names, got none", param_hint="--presets")
    chosen = csv_list(presets) if presets is not None else [None] if config_file else list(DEFAULT_PRESETS)
    specs = episode_specs(chosen, csv_list(levels), episodes,
                          [_integer(s, "--seeds") for s in csv_list(seeds)] or None, config_file)
    if dynamic and people not in (None, DYNAMIC_PEOPLE):
        raise click.UsageError(f"--dynamic is --people {DYNAMIC_PEOPLE}; got --people {people} as well")
    crowd = DYNAMIC_PEOPLE if dynamic else people or 0
    options = RunOptions(predictor=predictor, vpr=vpr, success_radius_m=success_radius, people=crowd,
                         lighting_shift=lighting_shift, camera_effects=camera_effects, cache_dir=str(out_dir / "cache"),
                         oracle=oracle, odometry_noise=_odometry_noise(odometry_noise), scenes=scenes,
                         map_source=map_source)
    require_writable(out_dir)
    if viewer is not None and len(specs) != 1:
        raise click.UsageError(f"--viewer shows one episode; this run has {len(specs)} (one preset, one level and "
                               "--episodes 1 or one --seeds value)")
    shown = make_viewer(viewer, save_rrd)
    run_benchmark(specs, options, out_dir / "results.jsonl", workers=workers, threads=threads, resume=resume,
                  viewer=shown)
    if shown is not None:
        shown.close()
    click.echo(write_reports(read_results(out_dir / "results.jsonl"), out_dir))


def _odometry_noise(value: str) -> float | None:
    if value.strip().lower() == "off":
        return None
    try:
        return float(value)
    except ValueError:
        raise click.BadParameter(f"expected a number ≥ 0 or 'off', got {value!r}", param_hint="--odometry-noise") from None


def _integer(value: str, option: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {value!r}", param_hint=option) from None


@click.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--plots/--no-plots", default=True, show_default=True, help="Top-down trajectory plot per episode.")
def report(run_dir: Path, plots: bool) -> None:
    """Regenerate the tables (and trajectory plots) of a benchmark run from its JSON lines."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import read_results

    records = read_results(run_dir / "results.jsonl")
    if not records:
        raise ValueError(f"{run_dir / 'results.jsonl'} holds no results")
    click.echo(write_reports(records, run_dir))
    if plots:
        from egonav.bench.plots import save_episode_plots

        count = save_episode_plots(records, run_dir)
        click.echo(f"wrote {count} trajectory plots to {run_dir / 'plots'}")


@click.command("demo")
@path_option("--out", "out_dir", default=Path("demo-output"), show_default=True, file_okay=False)
@config_options(default_preset=HEADLINE_PRESET)
@click.option("--predictor", default="gnm-sim", show_default=True, help=_PREDICTOR_HELP)
@click.option("--vpr", default="default", show_default=True, help=_VPR_HELP)
@viewer_options
def demo(out_dir: Path, preset_name: str | None, config_file: Path | None, predictor: str, vpr: str,
         viewer: str | None, save_rrd: Path | None) -> None:
    """The main job: build a scene, collect its map, run one medium episode, print SR/SPL and latency, plot."""
    from egonav.bench.demo import run_demo

    require_writable(out_dir)
    shown = make_viewer(viewer, save_rrd)
    run_demo(out_dir, preset_name, echo=click.echo, predictor=predictor, vpr=vpr, config_file=config_file,
             viewer=shown)
    if shown is not None:
        shown.close()
    if save_rrd is not None:
        click.echo(f"wrote the rerun recording {save_rrd}")


@click.command("navigate")
@path_option("--map", "map_dir", required=True, file_okay=False, exists=True, help="The map folder.")
@click.option("--scene", required=True, help="The simulator scene the map was recorded in, FAMILY:SEED (e.g. apartment:0).")
@click.option("--goal", "goal_node", type=click.IntRange(min=0), default=None, help="The goal as a node of the map.")
@path_option("--goal-image", default=None, dir_okay=False, exists=True,
             help="The goal as an image: the map node it shows, by place recognition over the whole map.")
@click.option("--start-node", type=click.IntRange(min=0), default=0, show_default=True,
              help="Where the robot starts (facing along the route).")
@config_options(default_preset=HEADLINE_PRESET)
@click.option("--predictor", default="default", show_default=True, help=_PREDICTOR_HELP)
@click.option("--vpr", default="default", show_default=True, help=_VPR_HELP)
@viewer_options
def navigate(map_dir: Path, scene: str, goal_node: int | None, goal_image: Path | None, start_node: int,
             preset_name: str | None, config_file: Path | None, predictor: str, vpr: str, viewer: str | None,
             save_rrd: Path | None) -> None:
    """Navigate a map of one's own in the simulated scene it was recorded in, to a goal node or goal image."""
    from egonav.bench.navigate import navigate_in_simulator
    from egonav.sim.layouts import FAMILIES
    from egonav.topomap.io import read_rgb

    family, _, seed = scene.partition(":")
    if family not in FAMILIES or not seed.isdigit():
        raise click.BadParameter(f"expected FAMILY:SEED with FAMILY one of {', '.join(FAMILIES)}, got {scene!r}",
                                 param_hint="--scene")
    if (goal_node is None) == (goal_image is None):
        raise click.UsageError("give the goal with --goal NODE or --goal-image IMG (one of them)")
    shown = make_viewer(viewer, save_rrd)
    result = navigate_in_simulator(map_dir, family, int(seed), goal_node=goal_node,
                                   goal_image=None if goal_image is None else read_rgb(goal_image),
                                   start_node=start_node, preset_name=preset_name, config_file=config_file,
                                   predictor=predictor, vpr=vpr, viewer=shown, echo=click.echo)
    if shown is not None:
        shown.close()
    record = result.run.record
    verdict = "SUCCESS" if record["success"] else f"FAILURE, cause {record['failure_cause']}"
    click.echo(f"{record['preset']}: node {record['start_node']} → {record['goal_node']}: {verdict} "
               f"({record['stop_reason']}); final distance {record['final_distance_m']:.2f} m, driven "
               f"{record['path_length_m']:.1f} m in {record['steps']} steps")
    if save_rrd is not None:
        click.echo(f"wrote the rerun recording {save_rrd}")
