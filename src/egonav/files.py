"""Atomic file writes: a file appears complete under its name or not at all (an interrupted write keeps the old one)."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

__all__ = ["atomic_path", "atomic_write", "remove_debris", "require_writable", "temporary_name"]


def temporary_name(prefix: str, suffix: str = "") -> str:
    """A unique hidden name ``prefix<pid>-<random><suffix>``: the writing process's id tells debris (its
    process is gone) from a write in progress (in another process, e.g. a benchmark worker)."""
    return f"{prefix}{os.getpid()}-{uuid.uuid4().hex[:8]}{suffix}"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_debris(folder: Path, prefix: str) -> None:
    """Remove what interrupted writes left in ``folder``: entries named by :func:`temporary_name` with
    ``prefix`` whose writing process no longer runs."""
    for entry in folder.glob(f"{prefix}*"):
        pid = entry.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and not _process_alive(int(pid)):
            shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink(missing_ok=True)


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A hidden temporary path beside ``path`` to write to (for writers that take a file name); moved onto
    ``path`` when the block ends, removed when it raises. The parent folder is created, and temporary files
    that an interrupted earlier write of ``path`` left are removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_debris(path.parent, f".{path.name}.")
    tmp = path.with_name(temporary_name(f".{path.name}.", ".tmp"))
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """An open file (``mode`` 'wb' or 'w') whose content replaces ``path`` once the block ends, flushed to disk."""
    with atomic_path(path) as tmp, open(tmp, mode) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


def require_writable(path: str | os.PathLike) -> None:
    """Raise PermissionError naming ``path`` unless a file or folder can be written there (checked on the
    nearest existing ancestor, so long work can be refused before it starts)."""
    target = Path(path)
    existing = next(p for p in (target, *target.parents) if p.exists())
    if existing.exists() and not existing.is_dir() and existing != target:
        raise PermissionError(f"{target}: cannot be written ({existing} is a file, not a folder)")
    folder = existing if existing.is_dir() else existing.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"{target}: cannot be written (no write permission in {folder})")
