import dataclasses

import pytest
import yaml

from egonav.config import (
    PRESETS,
    AgentConfig,
    StageNotImplementedError,
    config_digest,
    dump_config,
    load_config,
    missing_stages,
    preset,
    require_implemented,
    resolve_config,
)
from egonav.params import ConfigError, config_to_mapping
from egonav.refinement import RefinementConfig


def test_table_iii_defaults():
    c = AgentConfig()
    r = c.refinement
    assert (r.d_safe_m, r.d_prior_m, r.lambda_safe, r.lambda_coher, r.lambda_prior) == (0.8, 1.6, 0.5, 1.5, 1.0)
    assert (r.steepness_k, r.consistency_gamma, r.candidate_spacing_m) == (3.0, 0.2, 0.25)
    assert c.localization.j_max == 4
    assert c.topomap.node_spacing_m == 0.25


def test_every_field_documents_its_source():
    config = AgentConfig()
    for section in dataclasses.fields(config):
        for f in dataclasses.fields(getattr(config, section.name)):
            assert f.metadata.get("doc") and f.metadata.get("source"), f"{section.name}.{f.name}"


@pytest.mark.parametrize("name", list(PRESETS))
def test_yaml_round_trip_of_every_preset(name, tmp_path):
    config = preset(name)
    path = tmp_path / "c.yaml"
    path.write_text(dump_config(config))
    assert load_config(path) == config
    assert yaml.safe_load(dump_config(config)) == config_to_mapping(config)


def test_presets_follow_the_design_table():
    gnm, placenav, pf = preset("gnm"), preset("placenav"), preset("placenav-falco")
    assert gnm.planner.kind == "direct" and not gnm.localization.filtering
    assert gnm.localization.tracker == "temporal-distance" and gnm.prediction.predictor == "gnm-sim"
    assert (gnm.localization.temporal_radius_nodes, gnm.localization.close_threshold) == (4, 3.0)
    vint, nomad = preset("vint"), preset("nomad")
    for baseline, predictor in ((vint, "vint-sim"), (nomad, "nomad-sim")):  # the same navigate loop as gnm
        assert baseline.prediction.predictor == predictor and baseline.planner.kind == "direct"
        assert baseline.localization == gnm.localization
    assert (vint.prediction.context_size, nomad.prediction.context_size) == (5, 3)
    assert placenav.localization.tracker == "window" and not placenav.refinement.enabled
    assert pf.planner.kind == "falco" and not pf.modulation.enabled and not pf.refinement.enabled
    assert preset("egonav-refine").refinement.enabled and not preset("egonav-refine").modulation.enabled
    adaptive = preset("egonav-adaptive")
    assert adaptive.modulation.enabled and not adaptive.localization.recovery
    full = preset("egonav")
    assert full.localization.filtering and full.localization.recovery and full.modulation.enabled
    assert not preset("egonav-no-safe").refinement.use_safe
    assert not preset("egonav-no-coher").refinement.use_coher
    assert not preset("egonav-no-prior").refinement.use_prior
    assert full.localization.recovery_radius_hops == 0 and full.localization.recovery_mode == "replay"  # whole map
    for name, planner in (("placenav-bayes", "direct"), ("placenav-bayes-falco", "falco")):
        bayes = preset(name)
        assert bayes.localization.tracker == "bayes" and bayes.planner.kind == planner
        assert not bayes.refinement.enabled and not bayes.localization.recovery
        assert (bayes.localization.bayes_delta, bayes.localization.bayes_window_lower,
                bayes.localization.bayes_window_upper) == (10.0, -1, 2)
    plus = preset("egonav+")
    assert plus.localization.tracker == "odometry" and plus.localization.recovery_mode == "closed-loop"
    assert plus.refinement == full.refinement and plus.planner == full.planner and plus.modulation == full.modulation


def test_unknown_key_names_key_and_allowed_keys():
    with pytest.raises(ConfigError, match=r"refinement\.d_saf'.*allowed keys: .*d_safe_m"):
        load_config({"refinement": {"d_saf": 1.0}})


def test_unknown_section_is_an_error():
    with pytest.raises(ConfigError, match="'refinment': unknown key"):
        load_config({"refinment": {}})


def test_wrong_type_names_key():
    with pytest.raises(ConfigError, match=r"'refinement\.use_safe': expected true or false"):
        load_config({"refinement": {"use_safe": "yes"}})
    with pytest.raises(ConfigError, match=r"'localization\.j_max': expected an integer"):
        load_config({"localization": {"j_max": 4.5}})


def test_out_of_range_names_allowed_values():
    with pytest.raises(ConfigError, match=r"'refinement\.consistency_gamma': got 1\.5; allowed: a float in \[0\.0, 1\.0\]"):
        load_config({"refinement": {"consistency_gamma": 1.5}})
    with pytest.raises(ConfigError, match=r"'planner\.kind'.*allowed: one of 'falco', 'direct'"):
        load_config({"planner": {"kind": "teb"}})


def test_direct_construction_validates_too():
    with pytest.raises(ConfigError, match="d_safe_m"):
        RefinementConfig(d_safe_m=-1.0)


def test_the_bayes_transition_window_must_not_be_empty():
    with pytest.raises(ConfigError, match=r"localization\.bayes_window_upper.*> bayes_window_lower"):
        load_config({"localization": {"bayes_window_lower": 2, "bayes_window_upper": 2}})


def test_window_must_reach_past_j_max():
    with pytest.raises(ConfigError, match=r"localization\.window_ahead_nodes.*> j_max"):
        load_config({"localization": {"window_ahead_nodes": 4}})


def test_cross_stage_bounds_are_checked():
    with pytest.raises(ConfigError, match=r"modulation\.scale_min.*planner\.scale_s0"):
        load_config({"modulation": {"scale_min": 2.0}})
    with pytest.raises(ConfigError, match="modulation.enabled"):
        load_config({"refinement": {"enabled": False}})


def test_preset_key_in_file_picks_the_base(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("preset: placenav-falco\nplanner:\n  speed_v0_mps: 0.3\n")
    config = load_config(path)
    assert config.planner.speed_v0_mps == 0.3 and not config.refinement.enabled
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        load_config({"preset": "nope"})


def test_invalid_yaml_is_reported(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("refinement: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(path)


def test_a_backend_whose_code_cannot_load_is_reported_when_used():
    from egonav.vpr import DESCRIPTORS

    DESCRIPTORS.register("absent-test", "egonav.nowhere:factory", doc="a backend without its module")
    try:
        config = load_config({"vpr": {"backend": "absent-test"}})
        assert missing_stages(config) == ["vpr.backend = 'absent-test'"]
        with pytest.raises(StageNotImplementedError, match="absent-test"):
            require_implemented(config)
    finally:
        DESCRIPTORS.unregister("absent-test")
    assert missing_stages(preset("egonav")) == []


def test_a_file_on_a_preset_composes_preset_first(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("planner:\n  speed_v0_mps: 0.3\n")
    resolved = resolve_config("gnm", path)
    assert resolved.config.planner.speed_v0_mps == 0.3 and resolved.config.planner.kind == "direct"
    assert resolved.name == "gnm+mine.yaml"
    assert resolved.sources["planner.speed_v0_mps"] == str(path) and resolved.sources["planner.kind"] == "preset gnm"


def test_a_file_and_a_preset_that_disagree_are_refused(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("preset: placenav\n")
    with pytest.raises(ConfigError, match="sets preset 'placenav' but --preset is 'gnm'"):
        resolve_config("gnm", path)
    assert resolve_config("placenav", path).config == preset("placenav")


def test_a_file_without_a_preset_key_builds_on_the_default_preset_given(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("planner:\n  speed_v0_mps: 0.3\n")
    resolved = resolve_config(None, path, default_preset="egonav+")
    assert resolved.config.localization.tracker == "odometry" and resolved.config.planner.speed_v0_mps == 0.3
    assert resolve_config(None, path).config.localization.tracker == "window"  # egonav, the usual default
    path.write_text("preset: placenav\n")
    assert resolve_config(None, path, default_preset="egonav+").config == preset("placenav")


def test_a_missing_config_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="cannot read .*absent.yaml"):
        resolve_config(None, tmp_path / "absent.yaml")


def test_the_dump_names_what_set_each_overridden_value(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("localization:\n  window_ahead_nodes: 9\n")
    resolved = resolve_config("gnm", path)
    lines = dump_config(resolved.config, resolved.sources).splitlines()
    ahead = next(line for line in lines if line.strip().startswith("window_ahead_nodes:"))
    assert ahead.startswith("  window_ahead_nodes: 9") and f"source: {path} (default 8:" in ahead
    tracker = next(line for line in lines if line.strip().startswith("tracker:"))
    assert tracker.startswith("  tracker: temporal-distance") and "source: preset gnm (default 'window':" in tracker


def test_the_digest_tells_configurations_apart():
    assert config_digest(preset("egonav")) == config_digest(load_config({}))
    assert config_digest(preset("egonav")) != config_digest(preset("egonav-no-safe"))
    assert len(config_digest(preset("egonav"))) == 12
