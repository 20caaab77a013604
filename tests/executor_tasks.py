"""Episode tasks for the executor tests that need nothing of egonav, so that the workers which run them start quickly."""

import os
import signal
from pathlib import Path


def double(spec, options):
    return {"spec": spec, "value": 2 * spec + options}


def die_once(spec, options, *, marker_dir, victim):
    """Double ``spec``; the worker given ``victim`` first kills itself (a marker file says it did)."""
    marker = Path(marker_dir) / f"died-{spec}"
    if spec == victim and not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return double(spec, options)


def always_die(spec, options, *, victim):
    if spec == victim:
        os.kill(os.getpid(), signal.SIGKILL)
    return double(spec, options)
