"""The agent's configuration: the stages' configs composed, YAML load/dump, and the named presets.

Each stage defines its own frozen config class beside its code; this module sits above them and only
composes. The presets are the baselines and ablations of the paper (DESIGN.md section 5) expressed as
overrides of the full ``egonav`` configuration.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from egonav.localization import LocalizationConfig
from egonav.params import ConfigError, StageConfig, config_from_mapping, config_to_mapping, describe_field
from egonav.perception import PerceptionConfig
from egonav.planner import ModulationConfig, PlannerConfig
from egonav.planner.avoidance import AvoidanceConfig
from egonav.prediction import PredictionConfig
from egonav.refinement import RefinementConfig
from egonav.safety import SafetyConfig
from egonav.topomap.build import MapBuildConfig
from egonav.vpr import VprConfig

__all__ = [
    "HEADLINE_PRESET",
    "PRESETS",
    "AgentConfig",
    "ResolvedConfig",
    "StageNotImplementedError",
    "config_digest",
    "dump_config",
    "load_config",
    "missing_stages",
    "preset",
    "require_implemented",
    "resolve_config",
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
    avoidance: AvoidanceConfig = dataclasses.field(default_factory=AvoidanceConfig)
    safety: SafetyConfig = dataclasses.field(default_factory=SafetyConfig)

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
        if self.avoidance.enabled and not (self.refinement.enabled and p.kind == "falco"):
            raise ConfigError(
                "avoidance.enabled",
                "avoidance needs refinement.enabled (its bird's-eye grid shows the people) and planner.kind 'falco'; "
                "allowed: false here",
            )
        if self.localization.recovery and not self.localization.filtering:
            raise ConfigError("localization.recovery", "recovery needs localization.filtering (jump detection); allowed: false here")


# Without EgoNav's filtering the window is PlaceNav's symmetric ±2 nodes around the last match.
_NO_FILTERING = {"localization.filtering": False, "localization.recovery": False, "localization.window_ahead_nodes": 2}
_NO_REFINEMENT = {"refinement.enabled": False, "modulation.enabled": False}
_FIXED_FALCO = {"modulation.enabled": False}
# PD control toward the waypoint (PlaceNav's and the official GNM loop's), stopping where the tracker reaches the
# goal node, as those loops do: homing on a registered goal without obstacle avoidance drove into furniture
# (3 of placenav's short episodes, docs/benchmark.md)
_DIRECT = {"planner.kind": "direct", "localization.arrival": "tracker", **_NO_REFINEMENT}

# GNM's deployment: the closest node by GNM's temporal distance within ±4 of the last one (its --radius), the
# next node as subgoal when closer than 3 (its --close-threshold), no filtering; the shipped simulator-trained GNM
# unless --predictor names another model with a distance head (the official gnm:PATH, vint:PATH, nomad:PATH).
_GNM_RETRIEVAL = {"localization.tracker": "temporal-distance", "prediction.predictor": "gnm-sim"}
# ViNT's and NoMaD's deployments: the same navigate loop with the shipped simulator-trained ViNT and NoMaD
# (NoMaD: 3 context frames, as its nomad.yaml).
_VINT_RETRIEVAL = {**_GNM_RETRIEVAL, "prediction.predictor": "vint-sim"}
_NOMAD_RETRIEVAL = {**_GNM_RETRIEVAL, "prediction.predictor": "nomad-sim", "prediction.context_size": 3}

_EGONAV_PLUS = {"localization.tracker": "odometry", "localization.recovery_mode": "closed-loop", "vpr.backend": "vpr-sim"}

# PlaceNav's Bayesian querier in place of its sliding window (its own best configuration).
_BAYES = {**_NO_FILTERING, "localization.tracker": "bayes"}

PRESETS: dict[str, dict[str, Any]] = {
    "gnm": {**_NO_FILTERING, **_GNM_RETRIEVAL, **_DIRECT},
    "vint": {**_NO_FILTERING, **_VINT_RETRIEVAL, **_DIRECT},
    "nomad": {**_NO_FILTERING, **_NOMAD_RETRIEVAL, **_DIRECT},
    "placenav": {**_NO_FILTERING, **_DIRECT},
    "placenav-falco": {**_NO_FILTERING, **_NO_REFINEMENT},
    "placenav-bayes": {**_BAYES, **_DIRECT},
    "placenav-bayes-falco": {**_BAYES, **_NO_REFINEMENT},
    "egonav-refine": {**_NO_FILTERING, **_FIXED_FALCO},
    "egonav-adaptive": {**_NO_FILTERING},
    "egonav": {},
    "egonav-no-safe": {"refinement.use_safe": False},
    "egonav-no-coher": {"refinement.use_coher": False},
    "egonav-no-prior": {"refinement.use_prior": False},
    # ours: odometry in the tracker, closed-loop recovery, and the shipped learned descriptor, which beat HOG
    # in this preset on the published seeds (docs/benchmark.md: 86.7 % against 81.1 %)
    "egonav+": _EGONAV_PLUS,
    # egonav+ with velocity-aware avoidance of people; not egonav+'s default: with two walkers it arrived in
    # 50.0 % of medium episodes against egonav+'s 63.3 % (docs/benchmark.md, Table VII)
    "egonav+avoid": {**_EGONAV_PLUS, "avoidance.enabled": True},
}
"""Each preset as overrides of the default (full ``egonav``) configuration; see DESIGN.md section 5."""

HEADLINE_PRESET = "egonav+"
"""The preset the demo runs: the paper's method with the robot's wheel odometry (``egonav`` stays the
paper's, and the default everywhere else)."""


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


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (YAML would keep the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"key {key!r} is given twice (first on line "
                                                        f"{seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError("<file>", f"cannot read {path}: {err.strerror or err}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise ConfigError("<file>", f"{path} is not valid YAML: {getattr(err, 'problem', None) or err}{where}") from None
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError("<root>", f"{path}: expected a mapping of sections, got {type(data).__name__}")
    return dict(data)


def _flat_keys(data: Mapping[str, Any]) -> list[str]:
    return [f"{section}.{key}" if isinstance(values, Mapping) else str(section)
            for section, values in data.items() for key in (values if isinstance(values, Mapping) else [None])]


@dataclass(frozen=True)
class ResolvedConfig:
    """An effective configuration and where it came from: ``name`` labels it in records and tables (the
    preset's name, the file's, or ``preset+file`` for a file on an explicitly chosen preset), ``sources`` maps each dotted key that differs from the egonav defaults'
    origin to what set it (``preset gnm``, the file's path, ``--predictor``)."""

    config: AgentConfig
    name: str
    sources: Mapping[str, str]

    @property
    def digest(self) -> str:
        return config_digest(self.config)

    def with_overrides(self, overrides: Mapping[str, Any], source: str) -> ResolvedConfig:
        """Dotted-key overrides on top (e.g. the benchmark's ``--predictor``), recorded as set by ``source``."""
        if not overrides:
            return self
        config = config_from_mapping(AgentConfig, _nest(overrides), base=self.config)
        return ResolvedConfig(config, self.name, {**self.sources, **{k: source for k in overrides}})


def _split_preset(data: Mapping[str, Any], preset_name: str | None, origin: str,
                  default_preset: str = "egonav") -> tuple[str, dict[str, Any]]:
    """(base preset, section overrides) of a parsed file or mapping whose optional ``preset`` key names the
    base (``default_preset`` where neither it nor ``preset_name`` does); an explicit ``preset_name`` must
    agree with it."""
    data = dict(data)
    named = data.pop("preset", None)
    if named is not None and not isinstance(named, str):
        raise ConfigError("preset", f"expected a preset name, got {named!r}; allowed: " + ", ".join(PRESETS))
    if named is not None and preset_name is not None and named != preset_name:
        raise ConfigError("preset", f"{origin} sets preset {named!r} but --preset is {preset_name!r}")
    return preset_name or named or default_preset, data


def resolve_config(preset_name: str | None = None, config_file: str | Path | None = None, *,
                   default_preset: str = "egonav") -> ResolvedConfig:
    """The preset (default: the file's ``preset`` key, else ``default_preset``) with the YAML file on top,
    section by section.

    The file may name its base with a top-level ``preset`` key; given together with ``preset_name`` the two
    must agree. Unknown keys, wrong types and out-of-range values raise :class:`ConfigError`.
    """
    file_data = _read_yaml(Path(config_file)) if config_file is not None else {}
    base_name, data = _split_preset(file_data, preset_name, str(config_file), default_preset)
    base = preset(base_name)  # an unknown name is a ConfigError listing the presets
    sources = {key: f"preset {base_name}" for key in PRESETS[base_name]}
    config = config_from_mapping(AgentConfig, data, base=base)
    if config_file is None:
        return ResolvedConfig(config, base_name, sources)
    sources.update({key: str(config_file) for key in _flat_keys(data)})
    name = Path(config_file).name
    return ResolvedConfig(config, f"{preset_name}+{name}" if preset_name else name, sources)


def load_config(source: str | Path | Mapping[str, Any]) -> AgentConfig:
    """A configuration from a YAML file (or an already parsed mapping) whose optional top-level ``preset``
    key picks the base configuration; the other keys override it section by section."""
    if not isinstance(source, Mapping):
        return resolve_config(config_file=source).config
    base_name, data = _split_preset(source, None, "the mapping")
    return config_from_mapping(AgentConfig, data, base=preset(base_name))


def config_digest(config: AgentConfig) -> str:
    """12 hex digits of SHA-256 over the configuration's canonical JSON: equal digests, equal configurations."""
    text = json.dumps(config_to_mapping(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def dump_config(config: AgentConfig, sources: Mapping[str, str] | None = None) -> str:
    """YAML text of the full configuration, each key commented with its meaning, unit and source (what set
    it, for the keys in ``sources``)."""
    lines: list[str] = []
    mapping = config_to_mapping(config)
    sources = sources or {}
    for section in dataclasses.fields(config):
        lines.append(f"{section.name}:")
        stage = getattr(config, section.name)
        for f in dataclasses.fields(stage):
            scalar = yaml.safe_dump(mapping[section.name][f.name], default_flow_style=True).strip()
            scalar = scalar.removesuffix("\n...").removesuffix("...").strip()
            lines.append(f"  {f.name}: {scalar}  # {describe_field(f, sources.get(f'{section.name}.{f.name}'))}")
    return "\n".join(lines) + "\n"


class StageNotImplementedError(NotImplementedError):
    """A configuration selects a registered backend that cannot be loaded here (an optional extra is missing)."""


def _stage_registries() -> list[tuple[str, str, Any]]:
    from egonav.localization import TRACKERS
    from egonav.perception import SEGMENTERS
    from egonav.prediction import PREDICTORS
    from egonav.vpr import DESCRIPTORS

    return [("vpr", "backend", DESCRIPTORS), ("localization", "tracker", TRACKERS),
            ("prediction", "predictor", PREDICTORS), ("perception", "segmenter", SEGMENTERS)]


def missing_stages(config: AgentConfig) -> list[str]:
    """Descriptions of the backends this configuration selects whose code cannot be imported here."""
    missing = []
    for section, key, registry in _stage_registries():
        name = getattr(getattr(config, section), key)
        if not registry.available(name):
            missing.append(f"{section}.{key} = {name!r}")
    return missing


def require_implemented(config: AgentConfig, what: str = "this configuration") -> None:
    """Raise :class:`StageNotImplementedError` naming every backend the configuration needs that cannot load."""
    missing = missing_stages(config)
    if missing:
        raise StageNotImplementedError(f"{what} needs backends that cannot be loaded here (install the torch or "
                                       "onnx extra): " + "; ".join(missing))
