"""``egonav config …``: the effective configuration, the presets and the registered backends."""

from __future__ import annotations

import functools
from pathlib import Path

import click

from egonav.cli._common import path_option
from egonav.config import PRESETS, dump_config, missing_stages, resolve_config

__all__ = ["config_group", "config_options"]


def config_options(f=None, *, default_preset: str = "egonav"):
    """``--preset`` and ``--config``: a preset, with a YAML file on top (either alone); as
    ``@config_options(default_preset=NAME)`` for a command whose base preset is another."""
    if f is None:
        return functools.partial(config_options, default_preset=default_preset)
    f = path_option("--config", "config_file", default=None, dir_okay=False,
                    help="A YAML configuration on top of the preset (its own 'preset' key may pick the base).")(f)
    return click.option("--preset", "preset_name", type=click.Choice(list(PRESETS)), default=None,
                        help=f"Base preset (default: the file's 'preset' key, else {default_preset}).")(f)


@click.group("config")
def config_group() -> None:
    """Show configurations, presets and backends."""


@config_group.command("show")
@config_options
def config_show(preset_name: str | None, config_file: Path | None) -> None:
    """Print the effective configuration as YAML, with each value's meaning and what set it."""
    resolved = resolve_config(preset_name, config_file)
    click.echo(f"# configuration {resolved.name}, digest {resolved.digest}")
    missing = missing_stages(resolved.config)
    if missing:
        click.echo("# backends that cannot be loaded here (a missing extra): " + "; ".join(missing))
    click.echo(dump_config(resolved.config, resolved.sources), nl=False)


@config_group.command("presets")
def config_presets() -> None:
    """List the presets and what each changes from the full egonav configuration."""
    for name, overrides in PRESETS.items():
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items()) or "(the full system)"
        click.echo(f"{name:16s} {changes}")


@config_group.command("backends")
def config_backends() -> None:
    """List the registered backends of every stage (built in and from installed plugins)."""
    from egonav.localization import TRACKERS
    from egonav.perception import SEGMENTERS
    from egonav.prediction import PREDICTORS
    from egonav.vpr import DESCRIPTORS

    for key, registry in (("vpr.backend", DESCRIPTORS), ("localization.tracker", TRACKERS),
                          ("prediction.predictor", PREDICTORS), ("perception.segmenter", SEGMENTERS)):
        click.echo(f"{key} ({registry.signature}):")
        for line in registry.describe():
            click.echo(f"  {line}")
