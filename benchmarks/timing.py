"""Timing helpers shared by the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np


def time_ms(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[float, float]:
    """(median, minimum) wall time of ``fn()`` in milliseconds over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times)), 1000.0 * float(np.min(times))


def median_ms_over(fn: Callable[[object], object], items: Iterable[object]) -> float:
    """Median wall time (ms) of ``fn(item)`` over the items (one call each)."""
    times = []
    for item in items:
        start = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))
