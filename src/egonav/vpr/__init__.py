"""Visual place recognition: descriptor backends and matching (paper section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

from egonav.params import StageConfig, param
from egonav.registry import Registry
from egonav.runtime import runtime_param
from egonav.vpr.base import DescriptorBackend

__all__ = ["DESCRIPTORS", "VprConfig", "make_descriptor", "vpr_overrides"]

DESCRIPTORS = Registry("descriptor backend", "factory(config: VprConfig) -> DescriptorBackend")
"""Descriptor backends by name (``vpr.backend``)."""

DESCRIPTORS.register("thumbnail", "egonav.vpr.classical:thumbnail_backend",
                     doc="weight-free: patch-normalised 40×30 grey thumbnails")
DESCRIPTORS.register("hog", "egonav.vpr.classical:hog_backend",
                     doc="weight-free default: HOG of the 80×60 grey image")
DESCRIPTORS.register("vpr-sim", "egonav.vpr.vpr_sim:vpr_sim_backend",
                     doc="learned, shipped: small CNN + MixVPR aggregator trained on the simulator (256-d)")
DESCRIPTORS.register("mixvpr", "egonav.vpr.mixvpr:mixvpr_backend", doc="MixVPR (ResNet-50)",
                     needs_checkpoint=True)


@dataclass(frozen=True)
class VprConfig(StageConfig):
    """Which descriptor backend localizes the robot."""

    backend: str = param(
        "hog", doc="descriptor backend, a name of egonav.vpr.DESCRIPTORS (built in: 'hog', 'thumbnail', 'vpr-sim', "
        "'mixvpr')",
        source="DESIGN.md section 4; default chosen by benchmarks/vpr_eval.py", choices=DESCRIPTORS.names,
    )
    checkpoint: str = param("", doc="checkpoint file of a learned backend ('' for weight-free backends and for "
                            "vpr-sim's shipped weights)", source="user")
    runtime: str = runtime_param("the learned backends (vpr-sim, mixvpr)")
    hog_max_shift: int = param(
        2, doc="hog: a query and a view are compared over horizontal offsets of up to this many HOG block columns "
        "(11.25° of the 90° view each; 0: the plain cosine)", unit="block columns",
        source="our choice, measured by `egonav evaluate vpr` on held-out scenes (docs/localization.md)", lo=0, hi=6)
    hog_colour_weight: float = param(
        10.0, doc="hog: weight of each block's mean chromaticity (r, g less the image's mean) appended to its 36 HOG "
        "values (0: grey HOG alone)", source="our choice, measured on held-out scenes (docs/localization.md)",
        lo=0.0, hi=100.0)


def vpr_overrides(spec: str) -> dict[str, str]:
    """Config overrides of a ``--vpr`` value: 'default' (none), 'NAME' or 'NAME:CHECKPOINT'."""
    if spec == "default":
        return {}
    name, _, checkpoint = spec.partition(":")
    DESCRIPTORS.entry(name)
    return {"vpr.backend": name, "vpr.checkpoint": checkpoint}


def make_descriptor(config: VprConfig) -> DescriptorBackend:
    """The descriptor backend ``config`` selects; learned backends load their checkpoint (torch only then)."""
    DESCRIPTORS.require_checkpoint(config.backend, config.checkpoint, "vpr.checkpoint")
    return DESCRIPTORS.make(config.backend, config)
