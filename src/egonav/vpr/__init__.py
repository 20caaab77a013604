"""Visual place recognition: descriptor backends and matching (paper section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["VprConfig"]


@dataclass(frozen=True)
class VprConfig(StageConfig):
    """Which descriptor backend localizes the robot."""

    backend: str = param(
        "thumbnail", doc="descriptor backend: 'thumbnail' (weight-free default) or 'mixvpr' (needs a checkpoint)",
        source="DESIGN.md section 4", choices=("thumbnail", "mixvpr"),
    )
    checkpoint: str = param("", doc="checkpoint file of a learned backend ('' for weight-free backends)",
                            source="user")
