"""``egonav sweep``: a grid of configurations on the same episodes, ranked."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from egonav.cli._common import csv_list
from egonav.cli.run_options import condition_options, episode_options, execution_options, seed_list
from egonav.files import require_writable

__all__ = ["sweep"]


@click.command("sweep")
@click.option("--base", required=True, help="The configuration swept: a preset name, or a YAML configuration file.")
@click.option("--grid", "grid", multiple=True, required=True,
              help="An axis SECTION.KEY=V1,V2,… (repeat for more axes; the points are their Cartesian product).")
@click.option("--sample", type=click.IntRange(min=1), default=None,
              help="Run N points drawn at random (without replacement) from the product instead of all of it.")
@click.option("--seed", type=int, default=0, show_default=True, help="The seed of --sample's draw.")
@episode_options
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
    each = episode_seeds(csv_list(levels), episodes, seed_list(seeds))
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
