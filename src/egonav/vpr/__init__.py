"""Visual place recognition: descriptor backends and matching (paper section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param

__all__ = ["VprConfig", "make_backend"]


@dataclass(frozen=True)
class VprConfig(StageConfig):
    """Which descriptor backend localizes the robot."""

    backend: str = param(
        "hog", doc="descriptor backend: 'hog' (weight-free default, HOG of the reduced grey image), "
        "'thumbnail' (weight-free, patch-normalised thumbnails) or 'mixvpr' (needs a checkpoint)",
        source="DESIGN.md section 4; default chosen by benchmarks/vpr_eval.py", choices=("thumbnail", "hog", "mixvpr"),
    )
    checkpoint: str = param("", doc="checkpoint file of a learned backend ('' for weight-free backends)",
                            source="user")


BACKENDS = ("thumbnail", "hog", "mixvpr")


def make_backend(name: str, checkpoint: str = ""):
    """The descriptor backend of a name; learned backends load their checkpoint (torch imported only then)."""
    if name == "thumbnail":
        from egonav.vpr.classical import ThumbnailBackend

        return ThumbnailBackend()
    if name == "hog":
        from egonav.vpr.classical import HogBackend

        return HogBackend()
    if name == "mixvpr":
        if not checkpoint:
            raise ValueError("the mixvpr backend needs --checkpoint PATH (a MixVPR .ckpt or state_dict)")
        from egonav.vpr.mixvpr import MixVprBackend

        return MixVprBackend.from_checkpoint(checkpoint)
    raise ValueError(f"unknown descriptor backend {name!r}; allowed: {', '.join(BACKENDS)}")
