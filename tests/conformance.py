"""Helpers for the conformance tests: the fixtures' deterministic weight recipes (README section 2)."""

from __future__ import annotations

import hashlib
import json
import zlib
from pathlib import Path

import numpy as np
import pytest


def _find_conformance() -> Path:
    """The fixtures folder ``shared/conformance`` beside (or above) the repository."""
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "shared" / "conformance"
        if candidate.is_dir():
            return candidate
    return Path(__file__).resolve().parents[2] / "shared" / "conformance"


CONFORMANCE = _find_conformance()


def fixture(name: str) -> Path:
    """The path of a conformance fixture; the calling test is skipped, with the reason, when it is absent."""
    path = CONFORMANCE / name
    if not path.is_file():
        pytest.skip(f"conformance fixture {name} not found in {CONFORMANCE} (the shared/ folder beside the repository)")
    return path


def manifest(name: str, variant: str) -> list[tuple[str, tuple[int, ...], str]]:
    data = json.loads(fixture(name).read_text())
    return [(k, tuple(shape), dtype) for k, shape, dtype in data[variant]]


def recipe_weights(entries, rule: str, constructed: dict | None = None) -> dict[str, np.ndarray]:
    """Weights from recipe R1 or R2, seeded by each key's crc32; ``constructed`` values are kept as given."""
    out = {}
    for key, shape, dtype in entries:
        last = key.rsplit(".", 1)[-1]
        if key.endswith("num_batches_tracked"):
            out[key] = np.zeros(shape, dtype=np.int64)
            continue
        if constructed and key in constructed:
            out[key] = constructed[key]
            continue
        u = np.random.default_rng(zlib.crc32(key.encode("utf-8"))).random(shape)
        s = (2.0 * u - 1.0) * np.sqrt(3.0)
        if last == "running_var":
            value = 0.5 + u
        elif last == "running_mean":
            value = 0.1 * s
        elif rule == "R1" and (len(shape) <= 1 or key.endswith("Geo.weight") or last.startswith("gamma")):
            value = 1.0 + 0.1 * s if (last == "weight" or last.startswith("gamma")) else 0.02 * s
        elif rule == "R2" and len(shape) == 1:
            value = 1.0 + 0.1 * s if last == "weight" else 0.02 * s
        else:
            fan_in = int(np.prod(shape[1:]))
            value = s / np.sqrt(fan_in) if rule == "R1" else s * np.sqrt(2.0 / fan_in)
        out[key] = np.asarray(value, dtype=np.float32)
    return out


def checksum(entries, weights: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for key, _, _ in entries:
        h.update(np.ascontiguousarray(weights[key]).astype(weights[key].dtype.newbyteorder("<")).tobytes())
    return h.hexdigest()
