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
