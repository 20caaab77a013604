"""Procedural textures: deterministic 64×64 RGB images from a small recipe.

A recipe is a dict ``{"pattern": ..., "colors": [[r, g, b], [r, g, b]], "seed": int}``; the same
recipe always gives the same pixels. One texture tile covers one metre of surface.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PATTERNS", "random_recipe", "render_texture"]

PATTERNS = ("checker", "stripes", "noise", "wood", "brick", "dots", "plain")
TEXTURE_SIZE = 64


def random_recipe(rng: np.random.Generator, patterns: tuple[str, ...] = PATTERNS, *, dark: bool = False) -> dict:
    """A recipe with two related colours (``dark`` for floors and furniture)."""
    base = rng.uniform(0.15, 0.5, 3) if dark else rng.uniform(0.35, 0.95, 3)
    accent = np.clip(base + rng.uniform(-0.3, 0.3, 3), 0.0, 1.0)
    return {
        "pattern": str(rng.choice(patterns)),
        "colors": [np.round(base * 255).astype(int).tolist(), np.round(accent * 255).astype(int).tolist()],
        "seed": int(rng.integers(2**31)),
    }


def render_texture(recipe: dict) -> np.ndarray:
    """64×64×3 uint8 image of a recipe."""
    n = TEXTURE_SIZE
    rng = np.random.default_rng(recipe["seed"])
    v, u = np.mgrid[0:n, 0:n] / n
    pattern = recipe["pattern"]
    if pattern == "checker":
        k = int(rng.integers(2, 5))
        mix = ((np.floor(u * k) + np.floor(v * k)) % 2).astype(float)
    elif pattern == "stripes":
        k = int(rng.integers(3, 9))
        mix = (np.sin(2 * np.pi * k * (u if rng.random() < 0.5 else v)) > 0).astype(float)
    elif pattern == "noise":
        coarse = rng.random((8, 8))
        mix = np.kron(coarse, np.ones((n // 8, n // 8))) * 0.7 + rng.random((n, n)) * 0.3
    elif pattern == "wood":
        mix = 0.5 + 0.5 * np.sin(2 * np.pi * (6 * v + 0.6 * np.sin(2 * np.pi * 2 * u + rng.random() * 6)))
    elif pattern == "brick":
        rows = 8
        row = np.floor(v * rows)
        shifted = u * 4 + 0.5 * (row % 2)
        mortar = (np.abs(v * rows - np.round(v * rows)) < 0.08) | (np.abs(shifted - np.round(shifted)) < 0.04)
        mix = (~mortar).astype(float) * (0.8 + 0.2 * rng.random((n, n)))
    elif pattern == "dots":
        k = int(rng.integers(3, 7))
        mix = (np.hypot((u * k) % 1 - 0.5, (v * k) % 1 - 0.5) < 0.25).astype(float)
    elif pattern == "plain":
        mix = 0.1 * rng.random((n, n))
    else:
        raise ValueError(f"unknown texture pattern {pattern!r}; allowed: {', '.join(PATTERNS)}")
    a, b = (np.asarray(c, dtype=float) for c in recipe["colors"])
    img = a[None, None, :] * (1 - mix[..., None]) + b[None, None, :] * mix[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)
