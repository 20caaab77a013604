"""The agent's configuration: the stages' configs composed, YAML load/dump, and the named presets.

Each stage defines its own frozen config class beside its code; this module sits above them and only
composes. The presets are the baselines and ablations of the paper (DESIGN.md section 5) expressed as
overrides of the full ``egonav`` configuration.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from egonav.localization import LocalizationConfig
from egonav.params import ConfigError, StageConfig, config_from_mapping, config_to_mapping, describe_field
from egonav.perception import PerceptionConfig
from egonav.planner import ModulationConfig, PlannerConfig
from egonav.prediction import PredictionConfig
from egonav.refinement import RefinementConfig
from egonav.topomap.build import MapBuildConfig
from egonav.vpr import VprConfig

__all__ = [
    "PRESETS",
    "AgentConfig",
    "StageNotImplementedError",
    "dump_config",
    "load_config",
    "missing_stages",
    "preset",
    "require_implemented",
]


@dataclass(frozen=True)
class AgentConfig(StageConfig):
    """Everything an EgoNav agent needs, one section per pipeline stage."""

    topomap: MapBuildConfig = dataclasses.field(default_factory=MapBuildConfig)
    vpr: VprConfig = dataclasses.field(default_factory=VprConfig)
    localization: LocalizationConfig = dataclasses.field(default_factory=LocalizationConfig)
    prediction: PredictionConfig = dataclasses.field(default_factory=PredictionConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    refinement: RefinementConfig = dataclasses.field(default_factory=RefinementConfig)
    planner: PlannerConfig = dataclasses.field(default_factory=PlannerConfig)
    modulation: ModulationConfig = dataclasses.field(default_factory=ModulationConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        p, m = self.planner, self.modulation
        bounds = [
            ("modulation.scale_min", m.scale_min, "<=", "planner.scale_s0", p.scale_s0),
            ("modulation.tolerance_max", m.tolerance_max, ">=", "planner.tolerance_n0", p.tolerance_n0),
            ("modulation.horizon_min_m", m.horizon_min_m, "<=", "planner.horizon_r0_m", p.horizon_r0_m),
            ("modulation.speed_min_mps", m.speed_min_mps, "<=", "planner.speed_v0_mps", p.speed_v0_mps),
        ]
        for key, value, op, other_key, other in bounds:
            if not (value <= other if op == "<=" else value >= other):
                raise ConfigError(key, f"got {value}; allowed: a value {op} {other_key} ({other})")
        if m.enabled and not (self.refinement.enabled and p.kind == "falco"):
            raise ConfigError(
                "modulation.enabled",
                "modulation needs refinement.enabled (for d(w*) and δ) and planner.kind 'falco'; allowed: false here",
            )
        if self.localization.recovery and not self.localization.filtering:
            raise ConfigError("localization.recovery", "recovery needs localization.filtering (jump detection); allowed: false here")


# Without EgoNav's filtering the window is PlaceNav's symmetric ±2 nodes around the last match.
_NO_FILTERING = {"localization.filtering": False, "localization.recovery": False, "localization.window_ahead_nodes": 2}
_NO_REFINEMENT = {"refinement.enabled": False, "modulation.enabled": False}
_FIXED_FALCO = {"modulation.enabled": False}
_DIRECT = {"planner.kind": "direct", **_NO_REFINEMENT}

PRESETS: dict[str, dict[str, Any]] = {
    "gnm": {"localization.retrieval": "sequential", **_NO_FILTERING, **_DIRECT},
    "placenav": {**_NO_FILTERING, **_DIRECT},
    "placenav-falco": {**_NO_FILTERING, **_NO_REFINEMENT},
    "egonav-refine": {**_NO_FILTERING, **_FIXED_FALCO},
    "egonav-adaptive": {**_NO_FILTERING},
    "egonav": {},
    "egonav-no-safe": {"refinement.use_safe": False},
    "egonav-no-coher": {"refinement.use_coher": False},
    "egonav-no-prior": {"refinement.use_prior": False},
}
"""Each preset as overrides of the default (full ``egonav``) configuration; see DESIGN.md section 5."""


def _nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for dotted, value in overrides.items():
        section, key = dotted.split(".")
        nested.setdefault(section, {})[key] = value
    return nested


def preset(name: str) -> AgentConfig:
    """The configuration of a named preset (a baseline or ablation row)."""
    if name not in PRESETS:
        raise ConfigError("preset", f"unknown preset {name!r}; allowed: " + ", ".join(PRESETS))
    return config_from_mapping(AgentConfig, _nest(PRESETS[name]))


def load_config(source: str | Path | Mapping[str, Any]) -> AgentConfig:
    """Read a configuration from a YAML file (or an already parsed mapping).

    The optional top-level key ``preset`` picks the base configuration; the other keys override it
    section by section. Unknown keys, wrong types and out-of-range values raise :class:`ConfigError`.
    """
    if isinstance(source, Mapping):
        data: Any = dict(source)
    else:
        path = Path(source)
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as err:
            raise ConfigError("<file>", f"{path} is not valid YAML: {err}") from None
        data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError("<root>", f"expected a mapping of sections, got {type(data).__name__}")
    data = dict(data)
    base_name = data.pop("preset", "egonav")
    if not isinstance(base_name, str):
        raise ConfigError("preset", f"expected a preset name, got {base_name!r}; allowed: " + ", ".join(PRESETS))
    return config_from_mapping(AgentConfig, data, base=preset(base_name))


def dump_config(config: AgentConfig) -> str:
    """YAML text of the full configuration, each key commented with its meaning, unit and source."""
    lines: list[str] = []
    mapping = config_to_mapping(config)
    for section in dataclasses.fields(config):
        lines.append(f"{section.name}:")
        stage = getattr(config, section.name)
        for f in dataclasses.fields(stage):
            scalar = yaml.safe_dump(mapping[section.name][f.name], default_flow_style=True).strip()
            scalar = scalar.removesuffix("\n...").removesuffix("...").strip()
            lines.append(f"  {f.name}: {scalar}  # {describe_field(f)}")
    return "\n".join(lines) + "\n"


class StageNotImplementedError(NotImplementedError):
    """A configuration selects a stage or backend that this version of egonav does not have yet."""


# (section, field, value) → "module:attribute" that implements it. A stage that a configuration selects
# and that is absent here, or whose attribute cannot be imported, is reported as missing.
STAGE_IMPLEMENTATIONS: dict[tuple[str, str, Any], str] = {
    ("vpr", "backend", "hog"): "egonav.vpr.classical:HogBackend",
    ("vpr", "backend", "thumbnail"): "egonav.vpr.classical:ThumbnailBackend",
    ("vpr", "backend", "mixvpr"): "egonav.vpr.mixvpr:MixVprBackend",
    ("localization", "retrieval", "window"): "egonav.localization:PathTracker",
    ("localization", "retrieval", "sequential"): "egonav.agent:GNM_RADIUS",
    ("localization", "recovery", True): "egonav.localization:Recovery",
    ("prediction", "predictor", "map-poses"): "egonav.prediction.map_poses:MapPosePredictor",
    ("prediction", "predictor", "gnm"): "egonav.prediction.gnm:GnmPredictor",
    ("prediction", "predictor", "gnm-sim"): "egonav.prediction.gnm_sim:gnm_sim_predictor",
    ("planner", "kind", "direct"): "egonav.planner.direct:pd_command",
    ("perception", "segmenter", "ground-plane"): "egonav.perception.ground_plane:GroundPlaneSegmenter",
    ("perception", "segmenter", "sim-labels"): "egonav.perception.sim_labels:SimLabelSegmenter",
    ("perception", "segmenter", "onnx"): "egonav.perception.onnx_segmenter:OnnxSegmenter",
    ("perception", "segmenter", "dformerv2"): "egonav.perception.dformerv2_segmenter:DFormerV2Segmenter",
    ("refinement", "enabled", True): "egonav.refinement:refine_waypoint",
    ("planner", "kind", "falco"): "egonav.planner.falco:FalcoPlanner",
    ("modulation", "enabled", True): "egonav.planner.modulation:modulate",
}

_STAGE_SELECTORS: list[tuple[str, str]] = [
    ("vpr", "backend"),
    ("localization", "retrieval"),
    ("prediction", "predictor"),
    ("perception", "segmenter"),
    ("planner", "kind"),
]
_STAGE_SWITCHES: list[tuple[str, str, str]] = [
    ("localization", "recovery", "recovery"),
    ("refinement", "enabled", "refinement"),
    ("modulation", "enabled", "modulation"),
]


def missing_stages(config: AgentConfig) -> list[str]:
    """Descriptions of the stages this configuration needs that are not implemented."""
    needed = [(s, f, getattr(getattr(config, s), f), f"{s}.{f} = {getattr(getattr(config, s), f)!r}")
              for s, f in _STAGE_SELECTORS]
    needed += [(s, f, True, label) for s, f, label in _STAGE_SWITCHES if getattr(getattr(config, s), f)]
    missing = []
    for section, field_name, value, label in needed:
        target = STAGE_IMPLEMENTATIONS.get((section, field_name, value))
        if target is None or not _importable(target):
            missing.append(label)
    return missing


def _importable(target: str) -> bool:
    module_name, _, attribute = target.partition(":")
    try:
        return hasattr(importlib.import_module(module_name), attribute)
    except ImportError:
        return False


def require_implemented(config: AgentConfig, what: str = "this configuration") -> None:
    """Raise :class:`StageNotImplementedError` naming every missing stage the configuration needs."""
    missing = missing_stages(config)
    if missing:
        raise StageNotImplementedError(f"{what} needs stages that this egonav does not implement yet: " + "; ".join(missing))
