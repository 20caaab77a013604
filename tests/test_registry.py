"""The stage registries: names, lazy factories, user registration, the configuration's choices."""

import pytest

from egonav.config import load_config
from egonav.params import ConfigError
from egonav.prediction import PREDICTORS, PredictionConfig, make_predictor, predictor_overrides
from egonav.registry import BackendUnavailableError, Registry, UnknownBackendError
from egonav.sim.robot import RobotConfig
from egonav.vpr import DESCRIPTORS


def fixed_descriptor(config):
    """A module-level factory (importable by name) for the tests below."""
    from egonav.vpr.classical import ThumbnailBackend

    return ThumbnailBackend(width=8, height=6, patch=3)


@pytest.fixture
def registry():
    return Registry("widget", "factory(x) -> widget")


def test_a_string_entry_point_is_imported_only_when_made(registry):
    registry.register("json-dumps", "json:dumps", doc="serialises")
    assert registry.names() == ("json-dumps",)
    assert registry.make("json-dumps", [1]) == "[1]"


def test_a_callable_is_stored_by_its_import_path(registry):
    entry = registry.register("fixed", fixed_descriptor)
    assert entry.entry_point == f"{__name__}:fixed_descriptor"
    assert registry.make("fixed", None).dim == 48


def test_a_lambda_cannot_be_registered(registry):
    with pytest.raises(ValueError, match="not importable by name"):
        registry.register("anonymous", lambda config: None)


def test_names_are_unique_unless_replaced(registry):
    registry.register("a", "json:dumps")
    with pytest.raises(ValueError, match="already registered"):
        registry.register("a", "json:loads")
    registry.register("a", "json:loads", replace=True)
    assert registry.make("a", "[2]") == [2]


def test_an_unknown_name_lists_the_registered_ones(registry):
    registry.register("a", "json:dumps")
    with pytest.raises(UnknownBackendError, match="unknown widget 'b'; registered: a"):
        registry.make("b")


def test_a_missing_module_is_unavailable_not_a_crash(registry):
    registry.register("ghost", "egonav.nowhere:factory")
    assert not registry.available("ghost")
    with pytest.raises(BackendUnavailableError, match="cannot be loaded here"):
        registry.factory("ghost")


def test_a_registered_descriptor_becomes_a_configuration_choice():
    with pytest.raises(ConfigError, match="allowed: one of 'thumbnail', 'hog', 'vpr-sim', 'mixvpr'"):
        load_config({"vpr": {"backend": "tiny-test"}})
    DESCRIPTORS.register("tiny-test", fixed_descriptor)
    try:
        from egonav.vpr import make_descriptor

        config = load_config({"vpr": {"backend": "tiny-test"}})
        assert make_descriptor(config.vpr).name == "thumbnail-8x6-p3"
    finally:
        DESCRIPTORS.unregister("tiny-test")


def test_a_predictor_spec_is_name_and_checkpoint():
    assert predictor_overrides("default") == {}
    assert predictor_overrides("gnm:/w/gnm.pth") == {"prediction.predictor": "gnm", "prediction.checkpoint": "/w/gnm.pth",
                                                     "prediction.context_size": 5}  # GNM's released context
    with pytest.raises(UnknownBackendError, match="unknown waypoint predictor 'teleport'"):
        predictor_overrides("teleport")


def test_a_backend_that_needs_a_checkpoint_says_so():
    assert PREDICTORS.entry("gnm").needs_checkpoint and not PREDICTORS.entry("map-poses").needs_checkpoint
    with pytest.raises(ConfigError, match="prediction.checkpoint.*needs a checkpoint file"):
        make_predictor(PredictionConfig(predictor="gnm-onnx"), RobotConfig().camera())
