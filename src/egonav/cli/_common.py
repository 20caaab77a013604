"""What every command shares: the error boundary (one line, exit 2, no traceback) and small option parsers."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import click

from egonav.config import StageNotImplementedError
from egonav.params import ConfigError
from egonav.registry import BackendUnavailableError, UnknownBackendError
from egonav.topomap import MapFormatError, RecordingError

__all__ = ["USER_ERRORS", "EgonavGroup", "csv_list", "fail", "family_option", "make_viewer", "path_option", "size_hw",
           "viewer_options"]

USER_ERRORS = (ConfigError, MapFormatError, RecordingError, StageNotImplementedError,
               UnknownBackendError, BackendUnavailableError, FileExistsError, FileNotFoundError, PermissionError,
               ImportError, ValueError)
"""The library's errors about what a user gave it (checkpoint errors are ValueErrors): a command prints their
message on one line."""


def fail(message: str) -> None:
    """Print ``error: message`` on stderr and exit with status 2."""
    click.echo(f"error: {message}", err=True)
    sys.exit(2)


def _message(err: BaseException) -> str:
    if isinstance(err, ImportError) and not isinstance(err, BackendUnavailableError) and "pip install" not in str(err):
        return f"{err}; this needs an optional extra: pip install 'egonav[torch,onnx,sim,viz]'"
    if isinstance(err, OSError) and err.filename is not None:
        return f"{err.filename}: {err.strerror or err}"
    return str(err)


class EgonavGroup(click.Group):
    """A command group whose commands report :data:`USER_ERRORS` and bad options as one line instead of a
    traceback or a usage block."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except click.exceptions.NoArgsIsHelpError:
            raise
        except click.UsageError as err:
            command = err.ctx.command_path if err.ctx is not None else "egonav"
            fail(f"{command}: {err.format_message()} (see {command} --help)")
        except USER_ERRORS as err:
            fail(_message(err))


def csv_list(value: str | None) -> list[str]:
    """'a, b,,c' → ['a', 'b', 'c']."""
    return [v.strip() for v in (value or "").split(",") if v.strip()]


def size_hw(value: str) -> tuple[int, int]:
    """'240x320' → (240, 320)."""
    try:
        height, width = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected HxW such as 240x320, got {value!r}") from None
    return height, width


def path_option(*names: str, **kwargs) -> Callable:
    """A click option holding a Path."""
    file_okay, dir_okay = kwargs.pop("file_okay", True), kwargs.pop("dir_okay", True)
    exists = kwargs.pop("exists", False)
    return click.option(*names, type=click.Path(file_okay=file_okay, dir_okay=dir_okay, exists=exists,
                                                path_type=Path), **kwargs)


def viewer_options(f: Callable) -> Callable:
    """``--viewer rerun`` (a live rerun viewer) and ``--save FILE.rrd`` (the recording to a file, no window)."""
    f = path_option("--save", "save_rrd", default=None, dir_okay=False,
                    help="With --viewer rerun: write the recording to this .rrd file instead of opening a viewer.")(f)
    return click.option("--viewer", type=click.Choice(["rerun"]), default=None,
                        help="Show every step live in rerun (pip install 'egonav[rerun]').")(f)


def make_viewer(viewer: str | None, save_rrd: Path | None):
    """The viewer the options ask for, or None."""
    if viewer is None:
        if save_rrd is not None:
            raise click.UsageError("--save writes the viewer's recording: use it with --viewer rerun")
        return None
    from egonav.viz.rerun_view import RerunViewer

    return RerunViewer(save_path=save_rrd, spawn=save_rrd is None)


def family_option(f: Callable) -> Callable:
    """``--family``: one of the simulator's layout families."""
    from egonav.sim.layouts import FAMILIES

    return click.option("--family", required=True, type=click.Choice(list(FAMILIES)), help="Layout family.")(f)
