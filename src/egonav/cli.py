"""The ``egonav`` command line."""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np

from egonav import __version__
from egonav.config import PRESETS, dump_config, load_config, missing_stages, preset
from egonav.params import ConfigError
from egonav.topomap import (
    MapBuildConfig,
    MapFormatError,
    RecordingError,
    build_topomap,
    load_topomap,
    read_recording,
    save_topomap,
)


def _fail(message: str) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="egonav")
def main() -> None:
    """egonav: image-goal navigation on a topological map."""


@main.group("map")
def map_group() -> None:
    """Build and inspect topological maps."""


@map_group.command("build")
@click.option("--images", "images_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of RGB images.")
@click.option("--poses", "poses_csv", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="CSV with columns image,timestamp,x,y,yaw[,depth][,sequence] (metres, radians).")
@click.option("--depth", "depth_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of depth images (16-bit PNG in mm, or .npy in metres).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Map folder to write (replaced atomically if it exists).")
@click.option("--node-spacing", type=float, default=MapBuildConfig().node_spacing_m, show_default=True,
              help="Travel between kept frames (m).")
@click.option("--merge-radius", type=float, default=MapBuildConfig().merge_radius_m, show_default=True,
              help="Frames this close to an existing node merge into it as another view (m).")
def map_build(images_dir: Path, poses_csv: Path, depth_dir: Path | None, out_dir: Path,
              node_spacing: float, merge_radius: float) -> None:
    """Build a map from a folder of images and a CSV of poses."""
    try:
        config = MapBuildConfig(node_spacing_m=node_spacing, merge_radius_m=merge_radius)
        sequences = read_recording(images_dir, poses_csv, depth_dir)
        topomap = build_topomap(sequences, config)
    except (ConfigError, RecordingError, ValueError) as err:
        _fail(str(err))
    save_topomap(topomap, out_dir)
    frames = sum(len(s) for s in sequences)
    click.echo(f"wrote {out_dir}: {topomap.num_nodes} nodes, {len(topomap.views)} views, "
               f"{topomap.num_edges} edges from {frames} frames in {len(sequences)} sequence(s)")


@map_group.command("info")
@click.argument("map_dir", type=click.Path(path_type=Path))
def map_info(map_dir: Path) -> None:
    """Summarise a map: nodes, edges, views, components, extent."""
    try:
        topomap = load_topomap(map_dir)
    except MapFormatError as err:
        _fail(str(err))
    labels = topomap.components()
    sizes = np.bincount(labels)
    views_per_node = np.bincount(topomap.view_node, minlength=topomap.num_nodes)
    xy = topomap.poses[:, :2]
    h, w = topomap.views[0].rgb.shape[:2]
    has_depth = sum(v.depth is not None for v in topomap.views)
    click.echo(f"map:         {map_dir}")
    click.echo(f"nodes:       {topomap.num_nodes}")
    click.echo(f"edges:       {topomap.num_edges}")
    click.echo(f"views:       {len(topomap.views)} ({int((views_per_node > 1).sum())} nodes with more than one view,"
               f" at most {int(views_per_node.max())}); {has_depth} with depth; images {w}×{h}")
    click.echo(f"sequences:   {len({v.sequence for v in topomap.views})}")
    click.echo(f"components:  {len(sizes)} (sizes {sorted(sizes.tolist(), reverse=True)[:10]})")
    click.echo(f"extent:      x {xy[:, 0].min():.2f} .. {xy[:, 0].max():.2f} m, "
               f"y {xy[:, 1].min():.2f} .. {xy[:, 1].max():.2f} m")
    d = topomap.descriptors
    click.echo(f"descriptors: {'none' if d is None else f'{d.backend}, {d.dim}-d'}")


@main.group("config")
def config_group() -> None:
    """Show configurations and presets."""


@config_group.command("show")
@click.option("--preset", "preset_name", type=click.Choice(list(PRESETS)), default=None,
              help="Show this preset (default: the full egonav configuration).")
@click.option("--config", "config_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A YAML file to load and validate (its 'preset' key picks the base).")
def config_show(preset_name: str | None, config_file: Path | None) -> None:
    """Print the effective configuration as YAML, with each value's meaning and source."""
    try:
        if config_file is not None:
            config = load_config(config_file)
        else:
            config = preset(preset_name or "egonav")
    except ConfigError as err:
        _fail(str(err))
    missing = missing_stages(config)
    if missing:
        click.echo("# not implemented yet in this egonav, needed by this configuration: " + "; ".join(missing))
    click.echo(dump_config(config), nl=False)


@config_group.command("presets")
def config_presets() -> None:
    """List the presets and what each changes from the full egonav configuration."""
    for name, overrides in PRESETS.items():
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items()) or "(the full system)"
        click.echo(f"{name:16s} {changes}")


if __name__ == "__main__":
    main()
