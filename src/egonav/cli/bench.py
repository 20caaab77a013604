"""``egonav bench``, ``report``, ``demo`` and ``navigate``: simulator episodes, their tables and the main job."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from egonav.cli._common import csv_list, make_viewer, path_option, viewer_options
from egonav.cli.config import config_options
from egonav.cli.run_options import (
    PREDICTOR_HELP,
    VPR_HELP,
    condition_options,
    episode_options,
    execution_options,
    seed_list,
)
from egonav.config import HEADLINE_PRESET
from egonav.files import require_writable

__all__ = ["bench", "demo", "navigate", "report"]

DEFAULT_PRESETS = ("placenav", "placenav-falco", "egonav")


@click.command("bench")
@click.option("--presets", default=None, help="Comma-separated presets [default: placenav,placenav-falco,egonav; "
              "with --config: the file's configuration alone].")
@path_option("--config", "config_file", default=None, dir_okay=False,
             help="A YAML configuration to run (on each of --presets when given, else on its own base).")
@episode_options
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
    specs = episode_specs(chosen, csv_list(levels), episodes, seed_list(seeds), config_file)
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
@click.option("--predictor", default="gnm-sim", show_default=True, help=PREDICTOR_HELP)
@click.option("--vpr", default="default", show_default=True, help=VPR_HELP)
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
@click.option("--predictor", default="default", show_default=True, help=PREDICTOR_HELP)
@click.option("--vpr", default="default", show_default=True, help=VPR_HELP)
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
