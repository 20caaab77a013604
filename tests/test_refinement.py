import math

import numpy as np
import pytest
from scipy.ndimage import distance_transform_edt

from egonav.geometry import GridSpec, Pose2D
from egonav.perception.base import Segmentation
from egonav.perception.birdseye import OBSTACLE, TRAVERSABLE, UNSEEN, BirdsEyeGrid
from egonav.refinement import (
    RefinementConfig,
    coherence_energy,
    consistency_check,
    logistic,
    prior_energy,
    refine_waypoint,
    safety_energy,
    skeleton_candidates,
    weighted_clearance,
)

CFG = RefinementConfig()


def test_logistic_hand_values():
    assert logistic(0.0, 3.0) == pytest.approx(0.5)
    assert logistic(1.0, 3.0) == pytest.approx(1 / (1 + math.exp(-3)))


def test_safety_energy_is_one_half_at_d_safe():
    e = safety_energy(np.array([0.8, 1.8, 0.0]), CFG)
    np.testing.assert_allclose(e, [0.5, 1 / (1 + math.exp(3)), 1 / (1 + math.exp(-2.4))])


def test_coherence_energy_aligned_opposite_perpendicular():
    e = coherence_energy(np.array([[2.0, 0.0], [-1.0, 0.0], [0.0, 3.0], [1.0, 1.0], [0.0, 0.0]]), np.array([0.5, 0.0]))
    np.testing.assert_allclose(e, [0.0, 1.0, 0.5, 0.5 * (1 - math.sqrt(0.5)), 0.5])


def test_prior_energy_is_near_zero_for_the_prediction_and_half_at_d_prior():
    w_hat = np.array([1.0, 0.5, 0.2])
    e = prior_energy(np.array([[1.0, 0.5], [1.0 + 1.6, 0.5]]), w_hat, CFG)
    assert e[0] == pytest.approx(1 / (1 + math.exp(3 * 1.6)))  # 0.0082
    assert e[0] < 0.01 and e[1] == pytest.approx(0.5)
    assert CFG.d_prior_m == pytest.approx(1.6)


def test_consistency_check_fraction():
    trav = np.zeros((4, 5), bool)
    trav[2:] = True  # 10 traversable pixels
    depth = np.full((4, 5), 2.0, np.float32)
    depth[2, :2] = 0.5  # 2 of them nearer than d_safe: 20 % = γ passes
    seg = Segmentation(trav, trav.astype(np.float32))
    assert consistency_check(seg, depth, CFG) == (True, pytest.approx(0.2))
    depth[3, 0] = 0.3  # 30 % fails
    assert consistency_check(seg, depth, CFG)[0] is False


def _grid(state: np.ndarray, res=0.05, y_min=-2.0) -> BirdsEyeGrid:
    spec = GridSpec(0.0, y_min, res, *state.shape)
    obstacle = state == OBSTACLE
    clearance = distance_transform_edt(~obstacle, sampling=res) if obstacle.any() else np.full(state.shape, 4.0)
    conf = (state == TRAVERSABLE).astype(np.float32)
    return BirdsEyeGrid(spec, state.astype(np.uint8), conf, clearance.astype(np.float32))


def _corridor(width_m=1.0, length_m=3.0):
    """A straight corridor along x (0.5 → 0.5 + length), centred on y = 0, walls on both sides."""
    state = np.full((80, 80), UNSEEN, np.uint8)
    spec = GridSpec(0.0, -2.0, 0.05, 80, 80)
    xy = spec.centre_of(np.stack(np.meshgrid(np.arange(80), np.arange(80), indexing="ij"), -1))
    along = (xy[..., 0] > 0.5) & (xy[..., 0] < 0.5 + length_m)
    state[along & (np.abs(xy[..., 1]) < width_m / 2)] = TRAVERSABLE
    state[along & (np.abs(xy[..., 1]) >= width_m / 2) & (np.abs(xy[..., 1]) < width_m / 2 + 0.1)] = OBSTACLE
    return _grid(state)


def test_weighted_clearance_in_a_corridor():
    grid = _corridor(width_m=1.0)
    d = weighted_clearance(grid, np.array([[1.5, 0.01], [1.5, 0.33], [9.0, 0.0]]), window_m=0.0)
    assert d[0] == pytest.approx(0.5, abs=0.03)  # centre: half the width to the wall cells
    assert d[1] == pytest.approx(0.2, abs=0.01)  # cell centre y = 0.325, first wall cell centre 0.525
    assert np.isnan(d[2])  # outside the grid


def test_skeleton_candidates_are_spaced_along_the_medial_axis():
    grid = _corridor(width_m=1.0, length_m=3.0)
    candidates, skeleton = skeleton_candidates(grid, 0.25)
    assert skeleton.any()
    np.testing.assert_allclose(candidates[:, 1], 0.0, atol=0.06)  # on the corridor's centre line
    xs = np.sort(candidates[:, 0])
    assert 8 <= len(xs) <= 14
    assert np.median(np.diff(xs)) == pytest.approx(0.25, abs=0.03)


def test_refinement_moves_a_waypoint_off_the_wall_and_keeps_a_good_one():
    grid = _corridor(width_m=1.2, length_m=3.0)
    seg = Segmentation(np.ones((4, 4), bool), np.ones((4, 4), np.float32))
    depth = np.full((4, 4), 2.0, np.float32)
    here, ahead = Pose2D(0, 0, 0), Pose2D(2.0, 0, 0)
    on_wall = refine_waypoint(np.array([1.5, 0.55, 0.0]), seg, depth, grid, here, ahead, CFG)
    assert not on_wall.kept_prediction and abs(on_wall.w_star[1]) < 0.1 and on_wall.delta_m > 0.4
    assert on_wall.clearance_m > 0.5
    centred = refine_waypoint(np.array([1.5, 0.0, 0.0]), seg, depth, grid, here, ahead, CFG)
    assert centred.kept_prediction and centred.reason is None
    np.testing.assert_allclose(centred.w_star, [1.5, 0.0, 0.0])
    assert centred.energies.shape == (len(centred.candidates), 3)


def test_switched_off_terms_contribute_nothing():
    grid = _corridor()
    seg = Segmentation(np.ones((4, 4), bool), np.ones((4, 4), np.float32))
    depth = np.full((4, 4), 2.0, np.float32)
    cfg = RefinementConfig(use_safe=False, use_prior=False)
    result = refine_waypoint(np.array([1.5, 0.45, 0.0]), seg, depth, grid, Pose2D(0, 0, 0), Pose2D(2, 0, 0), cfg)
    assert (result.energies[:, 0] == 0).all() and (result.energies[:, 2] == 0).all()
    np.testing.assert_allclose(result.total, 1.5 * result.energies[:, 1])


@pytest.mark.parametrize("case, reason", [
    ("all NaN depth", "no traversable pixels"),
    ("no floor", "no traversable pixels"),
    ("too close", "consistency check failed"),
    ("outside", "outside the bird's-eye grid"),
    ("empty skeleton", "empty skeleton"),
    ("nan waypoint", "not finite"),
    ("disabled", "refinement disabled"),
])
def test_bad_situations_keep_the_prediction_and_say_why(case, reason):
    grid = _corridor()
    trav = np.ones((4, 4), bool)
    depth = np.full((4, 4), 2.0, np.float32)
    wp = np.array([1.5, 0.0, 0.1])
    cfg = CFG
    if case == "all NaN depth":
        depth[:] = np.nan
        trav[:] = False
    elif case == "no floor":
        trav[:] = False
    elif case == "too close":
        depth[:] = 0.3
    elif case == "outside":
        wp = np.array([-1.0, 0.0, 0.0])
    elif case == "empty skeleton":
        grid = _grid(np.full((80, 80), UNSEEN, np.uint8))
    elif case == "nan waypoint":
        wp = np.array([np.nan, 0.0, 0.0])
    elif case == "disabled":
        cfg = RefinementConfig(enabled=False)
    result = refine_waypoint(wp, Segmentation(trav, trav.astype(np.float32)), depth, grid, Pose2D(0, 0, 0),
                             Pose2D(2, 0, 0), cfg)
    assert result.kept_prediction and reason in result.reason
    assert np.isfinite(result.w_star).all() and result.delta_m == 0.0
