"""SR, SPL and the Wilson interval, against values worked out by hand."""

import math

import pytest

from egonav.bench.metrics import is_success, spl, sr_interval, summarise


def test_wilson_interval_of_half_of_thirty():
    # p = 0.5, n = 30, z = 1.96: centre 0.5, half-width 1.96 sqrt(0.25/30 + 3.8416/3600) / (1 + 3.8416/30) = 0.1685
    lo, hi = sr_interval(15, 30)
    assert lo == pytest.approx(0.3315, abs=1e-4) and hi == pytest.approx(0.6685, abs=1e-4)


def test_wilson_interval_at_the_extremes_stays_in_the_unit_interval():
    assert sr_interval(0, 30) == (0.0, pytest.approx(0.1135, abs=1e-4))  # z²/(n + z²) = 3.8416 / 33.8416
    assert sr_interval(30, 30) == (pytest.approx(0.8865, abs=1e-4), 1.0)
    assert all(math.isnan(v) for v in sr_interval(0, 0))


def test_spl_is_shortest_over_driven_for_a_success():
    assert spl(True, 5.0, 10.0) == 0.5
    assert spl(True, 5.0, 4.0) == 1.0  # driving less than the map's route is not rewarded beyond 1
    assert spl(False, 5.0, 5.0) == 0.0


def test_spl_refuses_a_zero_length_route():
    with pytest.raises(ValueError, match="shortest path"):
        spl(True, 0.0, 1.0)


def test_success_needs_a_stop_inside_the_radius_and_no_collision():
    assert is_success(True, 1.0, 0, 1.0)  # exactly on the radius counts
    assert not is_success(True, 1.01, 0, 1.0)
    assert not is_success(False, 0.2, 0, 1.0)  # the step limit or a collision ended it
    assert not is_success(True, 0.2, 1, 1.0)
    with pytest.raises(ValueError, match="success radius"):
        is_success(True, 0.2, 0, 0.0)


def test_summary_of_two_episodes():
    records = [{"success": True, "spl": 0.8}, {"success": False, "spl": 0.0}]
    s = summarise(records)
    assert s["n"] == 2 and s["sr"] == 50.0 and s["spl"] == pytest.approx(40.0)
    assert s["sr_lo"] == pytest.approx(100 * sr_interval(1, 2)[0])
