"""The ``egonav`` command line: one module per command group, each command parse → one library call → print."""

from __future__ import annotations

import click

from egonav import __version__
from egonav.cli._common import EgonavGroup
from egonav.cli.bench import bench, demo, navigate, report
from egonav.cli.config import config_group
from egonav.cli.maps import map_group, vpr_group
from egonav.cli.models import dataset_group, evaluate_group, export_group, segment, train_group
from egonav.cli.sim import sim_group
from egonav.cli.sweep import sweep
from egonav.cli.vint_models import train_vint_command  # noqa: F401 (registers the ViNT and NoMaD commands)
from egonav.cli.vpr_models import dataset_export_vpr  # noqa: F401 (registers the vpr-sim commands on their groups)

__all__ = ["main"]


@click.group(cls=EgonavGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="egonav")
def main() -> None:
    """egonav: image-goal navigation on a topological map."""


for command in (map_group, vpr_group, segment, dataset_group, train_group, evaluate_group, export_group, bench, sweep,
                report, demo, navigate, config_group, sim_group):
    main.add_command(command)
