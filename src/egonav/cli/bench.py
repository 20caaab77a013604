"""``egonav bench``, ``report`` and ``demo``: simulator episodes, their tables and the main job."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from pathlib import Path

import click

from egonav.cli._common import csv_list, make_viewer, path_option, viewer_options
from egonav.cli.config import config_options
from egonav.config import HEADLINE_PRESET
from egonav.files import require_writable

__all__ = ["bench", "condition_options", "demo", "execution_options", "navigate", "report", "sweep"]

DEFAULT_PRESETS = ("placenav", "placenav-falco", "egonav")
_PREDICTOR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a predictor of "
                   "egonav.prediction.PREDICTORS (map-poses, gnm-sim, gnm:PATH, gnm-onnx:PATH, vint:PATH, nomad:PATH, …)")
_VPR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a descriptor backend of "
             "egonav.vpr.DESCRIPTORS (hog, thumbnail, vpr-sim, mixvpr:PATH, …)")


def condition_options(f: Callable) -> Callable:
    """The conditions of the episodes (people, lighting, camera, odometry, scene set, predictor, descriptors,
    map source, success radius, oracle), handed to the command as one ``options`` (:class:`RunOptions`)."""

    @functools.wraps(f)
    def command(*, dynamic: bool, people: int | None, lighting_shift: bool, camera_effects: bool, odometry_noise: str,
                scenes: str, predictor: str, vpr: str, map_source: str, success_radius: float, oracle: str | None,
                **kwargs):
        from egonav.bench.runner import RunOptions
        from egonav.sim.episodes import DYNAMIC_PEOPLE

        if dynamic and people not in (None, DYNAMIC_PEOPLE):
            raise click.UsageError(f"--dynamic is --people {DYNAMIC_PEOPLE}; got --people {people} as well")
        options = RunOptions(predictor=predictor, vpr=vpr, success_radius_m=success_radius,
                             people=DYNAMIC_PEOPLE if dynamic else people or 0, lighting_shift=lighting_shift,
                             camera_effects=camera_effects, oracle=oracle, odometry_noise=_odometry_noise(odometry_noise),
                             scenes=scenes, map_source=map_source)
        return f(options=options, **kwargs)

    for option in reversed((
        click.option("--dynamic", is_flag=True, help="Two people cross the route (the same as --people 2)."),
        click.option("--people", type=click.IntRange(min=0), default=None,
                     help="People crossing the route in every episode (0, 2, 4, 8, …; social-force walkers)."),
        click.option("--lighting-shift", is_flag=True, help="Navigate under the shifted lighting (maps keep the default)."),
        click.option("--camera-effects", is_flag=True,
                     help="Add a real RGB-D camera's exposure drift, noise, motion blur, depth noise and edge holes."),
        click.option("--odometry-noise", default="1", show_default=True,
                     help="Wheel odometry in every observation, its errors times this (0: perfect; off: no odometry)."),
        click.option("--scenes", type=click.Choice(["eval", "tuning"]), default="eval", show_default=True,
                     help="Episodes in the twelve evaluation scenes, or in the five held-out scenes to tune parameters on."),
        click.option("--predictor", default="default", show_default=True, help=_PREDICTOR_HELP),
        click.option("--vpr", default="default", show_default=True, help=_VPR_HELP),
        click.option("--map-source", type=click.Choice(["collected", "ros1", "sqlite3", "mcap"]), default="collected",
                     show_default=True, help="Build each scene's map from its tour directly, or from the tour recorded "
                                             "as a ROS bag of that storage (docs/robot.md)."),
        click.option("--success-radius", type=float, default=1.0, show_default=True, help="Success radius (m)."),
        click.option("--oracle", type=click.Choice(["localization", "waypoint"]), default=None,
                     help="Diagnostic only: ground truth in place of the localization (start node, nearest node of Γ, "
                          "true heading, no recovery) or of the predictor (1 m ahead on the geodesic to the subgoal); "
                          "recorded per episode."),
    )):
        command = option(command)
    return command


def execution_options(f: Callable) -> Callable:
    """Where the episodes run and where their results go: ``--out`` and ``--resume`` as they are, and the
    ``--executor`` (with ``--workers``, ``--threads``, ``--address``) handed to the command as one ``executor``
    beside ``threads``."""

    @functools.wraps(f)
    def command(*, executor: str, address: str | None, workers: int, threads: int, **kwargs):
        from egonav.bench.executors import make_executor

        return f(executor=make_executor(executor, workers=workers, threads=threads, address=address), threads=threads,
                 **kwargs)

    for option in reversed((
        click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
                     help="Run the episodes in processes of this machine, or on a Ray cluster (pip install "
                          "'egonav[ray]'); the results file is written here either way."),
        click.option("--address", default=None,
                     help="The Ray cluster to join (auto: the one this machine belongs to; default: a local one)."),
        click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
                     help="Worker processes (local) or actors (Ray)."),
        click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
                     help="Inference threads per worker (torch and onnxruntime); workers × threads should not exceed "
                          "the cores."),
        path_option("--out", "out_dir", required=True, file_okay=False),
        click.option("--resume", is_flag=True, help="Skip the episodes already in OUT/results.jsonl (lost ones run again)."),
    )):
        command = option(command)
    return command


def _episode_options(f: Callable) -> Callable:
    """``--levels``, ``--episodes`` and ``--seeds``: which episodes each configuration runs."""
    f = click.option("--seeds", default=None, help="Comma-separated episode seeds (default: the published list 0..29).")(f)
    f = click.option("--episodes", type=click.IntRange(min=1), default=30, show_default=True,
                     help="Episodes per level: the first N seeds of the list.")(f)
    return click.option("--levels", default="short,medium,long", show_default=True,
                        help="Comma-separated distance levels.")(f)


@click.command("bench")
@click.option("--presets", default=None, help="Comma-separated presets [default: placenav,placenav-falco,egonav; "
              "with --config: the file's configuration alone].")
@path_option("--config", "config_file", default=None, dir_okay=False,
             help="A YAML configuration to run (on each of --presets when given, else on its own base).")
@_episode_options
@execution_options
@condition_options
@viewer_options
def bench(presets: str | None, config_file: Path | None, levels: str, episodes: int, seeds: str | None, executor,
          threads: int, out_dir: Path, resume: bool, options, viewer: str | None, save_rrd: Path | None) -> None:
    """Run configurations on simulator episodes; one JSON line per episode in OUT/results.jsonl, then the tables."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import episode_specs, read_results, run_benchmark

    if presets is not None and not csv_list(presets):
        raise click.BadParameter("expected comma-separated preset names, got none", param_hint="--presets")
    chosen = csv_list(presets) if presets is not None else [None] if config_file else list(DEFAULT_PRESETS)
    specs = episode_specs(chosen, csv_list(levels), episodes, _seeds(seeds), config_file)
    options = dataclasses.replace(options, cache_dir=str(out_dir / "cache"))
    require_writable(out_dir)
    if viewer is not None and len(specs) != 1:
        raise click.UsageError(f"--viewer shows one episode; this run has {len(specs)} (one preset, one level and "
                               "--episodes 1 or one --seeds value)")
    shown = make_viewer(viewer, save_rrd)
    run_benchmark(specs, options, out_dir / "results.jsonl", threads=threads, resume=resume, viewer=shown,
                  executor=executor)
    if shown is not None:
        shown.close()
    click.echo(write_reports(read_results(out_dir / "results.jsonl"), out_dir))


@click.command("sweep")
@click.option("--base", required=True, help="The configuration swept: a preset name, or a YAML configuration file.")
@click.option("--grid", "grid", multiple=True, required=True,
              help="An axis SECTION.KEY=V1,V2,… (repeat for more axes; the points are their Cartesian product).")
@click.option("--sample", type=click.IntRange(min=1), default=None,
              help="Run N points drawn at random (without replacement) from the product instead of all of it.")
@click.option("--seed", type=int, default=0, show_default=True, help="The seed of --sample's draw.")
@_episode_options
@execution_options
@condition_options
def sweep(base: str, grid: tuple[str, ...], sample: int | None, seed: int, levels: str, episodes: int,
          seeds: str | None, executor, threads: int, out_dir: Path, resume: bool, options) -> None:
    """Run a grid of configurations on the same episodes, one shared OUT/results.jsonl, then rank them."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import EpisodeSpec, episode_seeds, read_results, run_benchmark
    from egonav.bench.sweep import parse_axis, sweep_manifest, sweep_points, write_manifest, write_sweep_report
    from egonav.config import PRESETS, resolve_config

    # a preset's name, else a file (a name that is neither gets the unknown preset's error, which lists them)
    resolved = resolve_config(config_file=base) if base not in PRESETS and Path(base).is_file() else resolve_config(base)
    axes = [parse_axis(text) for text in grid]
    points = sweep_points(resolved, axes, sample, seed)
    each = episode_seeds(csv_list(levels), episodes, _seeds(seeds))
    specs = [EpisodeSpec(point.id, level, s, point.resolved.config) for point in points for level, s in each]
    options = dataclasses.replace(options, cache_dir=str(out_dir / "cache"))
    require_writable(out_dir)
    manifest = sweep_manifest(resolved, axes, points, sample, seed)
    write_manifest(out_dir, manifest, resume)
    click.echo(f"sweep: {len(points)} points × {len(each)} episodes = {len(specs)} episodes")
    run_benchmark(specs, options, out_dir / "results.jsonl", threads=threads, resume=resume, executor=executor)
    records = read_results(out_dir / "results.jsonl")
    write_reports(records, out_dir)
    click.echo(write_sweep_report(records, manifest, out_dir))


def _seeds(seeds: str | None) -> list[int] | None:
    return [_integer(s, "--seeds") for s in csv_list(seeds)] or None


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
    """Regenerate the tables (and trajectory plots) of a benchmark run from its JSON lines; for a sweep, also
    the ranking of its points and SR against each parameter."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import read_results
    from egonav.bench.sweep import read_manifest, write_sweep_report

    records = read_results(run_dir / "results.jsonl")
    if not records:
        raise ValueError(f"{run_dir / 'results.jsonl'} holds no results")
    click.echo(write_reports(records, run_dir))
    manifest = read_manifest(run_dir)
    if manifest is not None:
        click.echo(write_sweep_report(records, manifest, run_dir, plot=plots))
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
