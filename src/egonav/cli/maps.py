"""``egonav map …`` and ``egonav vpr …``: build, inspect, describe and collect maps; descriptors of images."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from egonav.cli._common import family_option, path_option
from egonav.files import require_writable
from egonav.topomap import MapBuildConfig, TopoMap, build_topomap, load_topomap, read_recording, save_topomap
from egonav.topomap.bags import DEFAULT_DEPTH_TOLERANCE_S
from egonav.topomap.recording import DEFAULT_MAX_STEP_M

__all__ = ["map_group", "vpr_group"]


@click.group("map")
def map_group() -> None:
    """Build and inspect topological maps."""


@map_group.command("build")
@path_option("--images", "images_dir", default=None, file_okay=False, help="Folder of RGB images (with --poses).")
@path_option("--poses", "poses_csv", default=None, dir_okay=False,
             help="CSV with columns image,timestamp,x,y,yaw[,depth][,sequence] (metres, radians).")
@path_option("--depth", "depth_dir", default=None, file_okay=False,
             help="Folder of depth images (16-bit PNG in mm, or .npy in metres).")
@path_option("--bag", "bags", multiple=True,
             help="A ROS 1 .bag file or ROS 2 bag folder (sqlite3 or mcap); repeat for several drives.")
@click.option("--colour-topic", default=None, help="Bag: colour image topic (detected when there is one).")
@click.option("--depth-topic", default=None, help="Bag: depth image topic registered to the colour camera.")
@click.option("--camera-info-topic", default=None, help="Bag: camera info topic (intrinsics stored in the map).")
@click.option("--odometry-topic", default=None, help="Bag: nav_msgs/Odometry topic of the poses.")
@click.option("--pose-frame", default=None, help="Bag: poses from TF, of --base-frame in this frame (e.g. map).")
@click.option("--base-frame", default=None, help="Bag: the robot's frame in TF (e.g. base_link).")
@click.option("--depth-tolerance", type=click.FloatRange(min=0.0), default=DEFAULT_DEPTH_TOLERANCE_S,
              show_default=True, help="Bag: largest stamp difference between a colour frame and its depth (s).")
@click.option("--no-depth", is_flag=True, help="Bag: build without depth even if the bag has a depth topic.")
@path_option("--out", "out_dir", required=True, file_okay=False,
             help="Map folder to write (replaced atomically if it exists).")
@click.option("--node-spacing", type=float, default=MapBuildConfig().node_spacing_m, show_default=True,
              help="Travel between kept frames (m).")
@click.option("--merge-radius", type=float, default=MapBuildConfig().merge_radius_m, show_default=True,
              help="Frames this close to an existing node merge into it as another view (m).")
@click.option("--max-step-m", type=click.FloatRange(min=0.0, min_open=True), default=DEFAULT_MAX_STEP_M,
              show_default=True, help="Folder recordings: refuse consecutive poses of one drive further apart (m).")
def map_build(images_dir: Path | None, poses_csv: Path | None, depth_dir: Path | None, bags: tuple[Path, ...],
              colour_topic: str | None, depth_topic: str | None, camera_info_topic: str | None,
              odometry_topic: str | None, pose_frame: str | None, base_frame: str | None, depth_tolerance: float,
              no_depth: bool, out_dir: Path, node_spacing: float, merge_radius: float, max_step_m: float) -> None:
    """Build a map from a recording: a folder of images with a CSV of poses, or ROS bags."""
    if bool(bags) == bool(images_dir or poses_csv):
        raise click.UsageError("give either --images with --poses, or one or more --bag")
    if not bags and not (images_dir and poses_csv):
        raise click.UsageError("--images and --poses go together")
    config = MapBuildConfig(node_spacing_m=node_spacing, merge_radius_m=merge_radius)
    require_writable(out_dir)
    from tqdm import tqdm

    if bags:
        from egonav.topomap.bags import build_map_from_bags

        with tqdm(unit="frame", desc="building") as bar:
            topomap, recordings = build_map_from_bags(
                bags, config, progress=bar, colour=colour_topic, depth=depth_topic, camera_info=camera_info_topic,
                odometry=odometry_topic, pose_frame=pose_frame, base_frame=base_frame,
                depth_tolerance_s=depth_tolerance, no_depth=no_depth)
        for r in recordings:
            click.echo(f"{r.path}: colour {r.topics.colour}, depth {r.topics.depth or 'none'}, camera info "
                       f"{r.topics.camera_info or 'none'}, poses {r.topics.pose_source}; {r.stats.summary()}")
        frames, drives = sum(r.stats.frames for r in recordings), len(recordings)
    else:
        sequences = read_recording(images_dir, poses_csv, depth_dir, max_step_m=max_step_m)
        frames, drives = sum(len(s) for s in sequences), len(sequences)
        with tqdm(total=frames, unit="frame", desc="building") as bar:
            topomap = build_topomap((_counted(s, bar) for s in sequences), config)
    save_topomap(topomap, out_dir)
    click.echo(f"wrote {out_dir}: {topomap.num_nodes} nodes, {len(topomap.views)} views, "
               f"{topomap.num_edges} edges from {frames} frames in {drives} sequence(s)")


def _counted(frames, bar):
    """The frames, advancing the progress bar by one for each."""
    for frame in frames:
        yield frame
        bar.update(1)


def _summary(map_dir: Path, topomap: TopoMap) -> list[str]:
    sizes = np.bincount(topomap.components())
    views_per_node = np.bincount(topomap.view_node, minlength=topomap.num_nodes)
    xy = topomap.poses[:, :2]
    h, w = topomap.views[0].rgb.shape[:2]
    has_depth = sum(v.depth is not None for v in topomap.views)
    d, c = topomap.descriptors, topomap.camera
    return [
        f"map:         {map_dir}",
        f"nodes:       {topomap.num_nodes}",
        f"edges:       {topomap.num_edges}",
        f"views:       {len(topomap.views)} ({int((views_per_node > 1).sum())} nodes with more than one view,"
        f" at most {int(views_per_node.max())}); {has_depth} with depth; images {w}×{h}",
        f"sequences:   {len({v.sequence for v in topomap.views})}",
        f"components:  {len(sizes)} (sizes {sorted(sizes.tolist(), reverse=True)[:10]})",
        f"extent:      x {xy[:, 0].min():.2f} .. {xy[:, 0].max():.2f} m, y {xy[:, 1].min():.2f} .. {xy[:, 1].max():.2f} m",
        f"descriptors: {'none' if d is None else f'{d.backend}, {d.dim}-d'}",
        f"camera:      {'not recorded' if c is None else f'{c.width}×{c.height}, fx {c.fx:.2f}, fy {c.fy:.2f}, cx {c.cx:.2f}, cy {c.cy:.2f} px'}",
    ]


@map_group.command("info")
@click.argument("map_dir", type=click.Path(path_type=Path))
def map_info(map_dir: Path) -> None:
    """Summarise a map: nodes, edges, views, components, extent."""
    click.echo("\n".join(_summary(map_dir, load_topomap(map_dir))))


@map_group.command("show")
@click.argument("map_dir", type=click.Path(path_type=Path))
@path_option("--out", "out_file", required=True, dir_okay=False, help="PNG to write.")
@click.option("--thumbnails", type=click.IntRange(min=0, max=12), default=6, show_default=True,
              help="Views of this many nodes spread over the map.")
def map_show(map_dir: Path, out_file: Path, thumbnails: int) -> None:
    """Draw a map: nodes, edges, merged revisits, headings and a few thumbnails."""
    from egonav.files import atomic_write
    from egonav.viz.map_plot import save_map_plot

    require_writable(out_file)
    topomap = load_topomap(map_dir)
    with atomic_write(out_file) as f:
        save_map_plot(f, topomap, thumbnails=thumbnails)
    click.echo(f"wrote {out_file}")


def _descriptor_options(f):
    from egonav.vpr import DESCRIPTORS, VprConfig

    f = path_option("--checkpoint", default=None, dir_okay=False, help="Checkpoint of a learned backend (mixvpr: required; vpr-sim: default the shipped weights).")(f)
    return click.option("--backend", type=click.Choice(list(DESCRIPTORS.names())), default=VprConfig().backend,
                        show_default=True, help="Descriptor backend.")(f)


def _descriptor(backend: str, checkpoint: Path | None):
    from egonav.vpr import VprConfig, make_descriptor

    return make_descriptor(VprConfig(backend=backend, checkpoint=str(checkpoint) if checkpoint else ""))


@map_group.command("describe")
@click.argument("map_dir", type=click.Path(path_type=Path))
@_descriptor_options
def map_describe(map_dir: Path, backend: str, checkpoint: Path | None) -> None:
    """Compute and store a descriptor for every view of a map (replacing any earlier ones)."""
    from egonav.topomap import save_descriptors
    from egonav.vpr.matching import describe_map

    topomap = load_topomap(map_dir)
    descriptors = describe_map(topomap, _descriptor(backend, checkpoint))
    save_descriptors(map_dir, descriptors)
    click.echo(f"stored {len(topomap.views)} descriptors ({descriptors.backend}, {descriptors.dim}-d) in {map_dir}")


@map_group.command("collect")
@family_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--lighting", type=click.Choice(["default", "shifted"]), default="default", show_default=True)
@click.option("--pose-noise", type=float, default=0.0, show_default=True, help="Position noise std (m).")
def map_collect(family: str, seed: int, out_dir: Path, lighting: str, pose_noise: float) -> None:
    """Drive the mapping tour in a simulator scene and write the map."""
    from egonav.sim.collect import CollectionConfig, collect_map
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import Lighting

    config = CollectionConfig(pose_noise_m=pose_noise)
    require_writable(out_dir)  # before the tour is driven
    light = Lighting.shifted() if lighting == "shifted" else Lighting()
    topomap = collect_map(generate_scene(family, seed), config=config, lighting=light)
    save_topomap(topomap, out_dir)
    click.echo(f"wrote {out_dir}: {topomap.num_nodes} nodes, {len(topomap.views)} views, {topomap.num_edges} edges")


@click.group("vpr")
def vpr_group() -> None:
    """Place-recognition descriptors outside the agent."""


@vpr_group.command("embed")
@_descriptor_options
@path_option("--out", "out_file", required=True, dir_okay=False,
             help="Output .npy file: an N×D float32 array, rows in the order of the images.")
@click.argument("images", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path))
def vpr_embed(backend: str, checkpoint: Path | None, out_file: Path, images: tuple[Path, ...]) -> None:
    """Write the descriptors of IMAGE... to an .npy file."""
    from egonav.files import atomic_write
    from egonav.topomap.io import read_rgb

    require_writable(out_file)
    model = _descriptor(backend, checkpoint)
    vectors = model.describe([read_rgb(p) for p in images])
    with atomic_write(out_file) as f:
        np.save(f, vectors.astype(np.float32), allow_pickle=False)
    click.echo(f"wrote {out_file}: {vectors.shape[0]}×{vectors.shape[1]} ({model.name})")
