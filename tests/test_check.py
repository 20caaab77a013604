"""egonav.check tells an implementer what their backend gets wrong, and passes the built-in ones."""

import numpy as np
import pytest

from egonav.check import (
    DEFAULT_CAMERA,
    DEFAULT_MOUNT,
    CheckFailed,
    check_descriptor,
    check_predictor,
    check_segmenter,
    synthetic_frame,
)
from egonav.perception import SEGMENTERS, PerceptionConfig, make_segmenter
from egonav.perception.base import Segmentation, check_rgbd
from egonav.prediction import PredictionConfig, make_predictor
from egonav.prediction.base import WaypointPrediction
from egonav.vpr.base import check_images


def _problems(check, backend) -> list[str]:
    with pytest.raises(CheckFailed) as caught:
        check(backend)
    return caught.value.problems


def test_the_synthetic_frame_is_floor_below_a_wall():
    frame = synthetic_frame()
    assert frame.rgb.shape == (240, 320, 3) and frame.depth.dtype == np.float32
    assert np.isfinite(frame.depth).all() and frame.depth.max() <= 3.0 / np.cos(np.radians(45)) + 1e-3
    assert (frame.labels[-1] == 1).all() and (frame.labels[0] == 2).all()  # bottom row floor, top row wall


class UnnormalisedDescriptor:
    """Rows of the batch size: neither unit length nor independent of the batch."""

    name, dim = "raw", 4

    def describe(self, images):
        images = check_images(images)
        return np.stack([np.full(4, float(len(images)), np.float32) + np.float32(img.mean()) for img in images])


def test_a_descriptor_without_unit_norm_is_caught():
    problems = _problems(check_descriptor, UnnormalisedDescriptor())
    assert any("unit L2 norm" in p for p in problems)
    assert any("depends on its batch" in p for p in problems)


class BlindDescriptor:
    name, dim = "blind", 2

    def describe(self, images):
        return np.tile(np.array([[1.0, 0.0]], np.float32), (len(list(images)), 1))


def test_a_descriptor_that_ignores_the_image_and_bad_input_is_caught():
    problems = _problems(check_descriptor, BlindDescriptor())
    assert any("mirrored image" in p for p in problems) and any("must raise ValueError" in p for p in problems)


class ForgetfulPredictor:
    """Its waypoint grows with every frame ever pushed: reset() forgets nothing."""

    name = "forgetful"

    def __init__(self):
        self.frames = 0

    def reset(self):
        pass

    def push(self, rgb, time_s):
        self.frames += 1

    def predict(self, query):
        w = np.array([0.1 * self.frames, 0.0, 0.0])
        return WaypointPrediction(w, w[None])


def test_a_predictor_whose_reset_forgets_nothing_is_caught():
    assert any("reset" in p for p in _problems(check_predictor, ForgetfulPredictor()))


class NanPredictor(ForgetfulPredictor):
    name = ""

    def predict(self, query):
        w = np.array([np.nan, 0.0, 0.0])
        return WaypointPrediction(w, np.zeros((2, 3)))


def test_a_predictor_with_nan_waypoints_and_no_name_is_caught():
    problems = _problems(check_predictor, NanPredictor())
    assert any("'name'" in p for p in problems) and any("3 finite numbers" in p for p in problems)


class OverconfidentSegmenter:
    name = "overconfident"

    def reset(self):
        pass

    def segment(self, rgb, depth, *, labels=None):
        check_rgbd(rgb, depth)
        return Segmentation(np.ones(depth.shape, bool), np.full(depth.shape, 2.0))


def test_a_segmenter_with_confidence_outside_zero_one_is_caught():
    problems = _problems(check_segmenter, OverconfidentSegmenter())
    assert any("float32" in p for p in problems)


class PositionalSegmenter:
    """The protocol before labels became an explicit keyword."""

    name = "old"

    def reset(self):
        pass

    def segment(self, rgb, depth):
        return Segmentation(np.ones(depth.shape, bool), np.ones(depth.shape, np.float32))


def test_a_segmenter_without_the_labels_keyword_is_caught():
    problems = _problems(check_segmenter, PositionalSegmenter())
    assert any("unexpected keyword argument 'labels'" in p for p in problems)


@pytest.mark.parametrize("name", ["map-poses"])
def test_builtin_predictors_pass(name):
    check_predictor(make_predictor(PredictionConfig(predictor=name), DEFAULT_CAMERA))


@pytest.mark.parametrize("name", ["ground-plane", "sim-labels"])
def test_builtin_segmenters_pass(name):
    assert name in SEGMENTERS.names()
    check_segmenter(make_segmenter(PerceptionConfig(segmenter=name), DEFAULT_CAMERA, DEFAULT_MOUNT))


def test_the_shipped_gnm_passes():
    pytest.importorskip("torch")
    check_predictor(make_predictor(PredictionConfig(predictor="gnm-sim"), DEFAULT_CAMERA))
