"""``egonav sim …``: the embedded simulator's layout families and scene previews."""

from __future__ import annotations

from pathlib import Path

import click

from egonav.cli._common import family_option, path_option

__all__ = ["sim_group"]


@click.group("sim")
def sim_group() -> None:
    """The embedded simulator: layout families and previews."""


@sim_group.command("families")
def sim_families() -> None:
    """List the procedural layout families."""
    from egonav.sim.layouts import FAMILY_DESCRIPTIONS

    for name, text in FAMILY_DESCRIPTIONS.items():
        click.echo(f"{name:10s} {text}")


@sim_group.command("preview")
@family_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--views", type=click.IntRange(min=0, max=20), default=3, show_default=True,
              help="Camera views along the tour.")
def sim_preview(family: str, seed: int, out_dir: Path, views: int) -> None:
    """Write a top-down PNG (boxes, free space, tour, map nodes) and camera views (RGB, depth, labels)."""
    from egonav.files import require_writable
    from egonav.sim.preview import write_preview

    require_writable(out_dir)
    click.echo(write_preview(family, seed, out_dir, views))


@sim_group.command("record")
@family_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@path_option("--out", "out_path", required=True,
             help="The bag to write: a .bag file (ros1) or a ROS 2 bag folder (sqlite3, mcap); must not exist.")
@click.option("--storage", type=click.Choice(["ros1", "sqlite3", "mcap"]), default="ros1", show_default=True)
@click.option("--poses", "pose_source", type=click.Choice(["odometry", "tf"]), default="odometry", show_default=True,
              help="nav_msgs/Odometry on /odom, or TF map → odom → base_link.")
@click.option("--compressed", is_flag=True, help="JPEG colour and compressedDepth PNG instead of raw images.")
@click.option("--depth-encoding", type=click.Choice(["16UC1", "32FC1"]), default="16UC1", show_default=True)
def sim_record(family: str, seed: int, out_path: Path, storage: str, pose_source: str, compressed: bool,
               depth_encoding: str) -> None:
    """Drive the mapping tour of a scene and write it as a ROS bag, as a robot would record it."""
    from egonav.sim.collect import tour_frames
    from egonav.sim.layouts import generate_scene
    from egonav.sim.robot import RobotConfig
    from egonav.topomap.bags import write_bag

    if out_path.exists():
        raise FileExistsError(f"{out_path} exists; a bag is never overwritten")
    robot = RobotConfig()
    frames = tour_frames(generate_scene(family, seed), robot)
    write_bag(out_path, frames, robot.camera(), storage=storage, pose_source=pose_source, compressed=compressed,
              depth_encoding=depth_encoding)
    click.echo(f"wrote {out_path}: {len(frames)} frames of the {family} {seed} mapping tour ({storage}, poses from "
               f"{pose_source}{', compressed' if compressed else ''})")
