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

__all__ = ["USER_ERRORS", "EgonavGroup", "csv_list", "fail", "family_option", "path_option", "size_hw"]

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


def family_option(f: Callable) -> Callable:
    """``--family``: one of the simulator's layout families."""
    from egonav.sim.layouts import FAMILIES

    return click.option("--family", required=True, type=click.Choice(list(FAMILIES)), help="Layout family.")(f)
