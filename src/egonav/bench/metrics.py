"""Navigation metrics: success, SPL and the Wilson interval of a success rate (pure functions)."""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["is_success", "spl", "sr_interval", "summarise"]


def is_success(stopped_by_agent: bool, final_distance_m: float, collisions: int, success_radius_m: float) -> bool:
    """An episode succeeds when the agent stopped of its own accord within ``success_radius_m`` (Euclidean)
    of the goal and never collided."""
    if success_radius_m <= 0:
        raise ValueError(f"the success radius must be > 0 m, got {success_radius_m}")
    return bool(stopped_by_agent and final_distance_m <= success_radius_m and collisions == 0)


def spl(success: bool, shortest_m: float, driven_m: float) -> float:
    """Success weighted by path length, S · ℓ / max(p, ℓ), of one episode (ℓ = ``shortest_m``, p = ``driven_m``)."""
    if shortest_m <= 0:
        raise ValueError(f"the shortest path must be > 0 m, got {shortest_m}")
    return float(success) * shortest_m / max(driven_m, shortest_m)


def sr_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate (95 % for z = 1.96); (NaN, NaN) for n = 0."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(records: Sequence[dict]) -> dict:
    """n, SR (%), its 95 % interval (%) and SPL (%) of a group of episode records."""
    n = len(records)
    wins = sum(bool(r["success"]) for r in records)
    lo, hi = sr_interval(wins, n)
    return {"n": n, "sr": 100.0 * wins / n if n else math.nan, "sr_lo": 100 * lo, "sr_hi": 100 * hi,
            "spl": 100.0 * sum(r["spl"] for r in records) / n if n else math.nan}
