"""Failure causes, each on a hand-made episode."""

import numpy as np
import pytest

from egonav.bench.attribution import CORRIDOR_M, attribute_failure, distance_to_polyline

ROUTE = np.array([[0.0, 0.0], [10.0, 0.0]])  # a straight 10 m route along x
DT = 0.2


def _failure(trajectory, geodesic=None, *, stop="step limit", kinds=(), where=(), final=5.0):
    trajectory = np.asarray(trajectory, float)
    geodesic = np.full(len(trajectory), 5.0) if geodesic is None else np.asarray(geodesic, float)
    return attribute_failure(stop_reason=stop, collision_kinds=list(kinds), collision_xy=list(where),
                             trajectory=trajectory, geodesic_to_goal_m=geodesic, route_xy=ROUTE,
                             final_distance_m=final, success_radius_m=1.0, control_period_s=DT)


def test_distance_to_a_polyline_by_hand():
    d = distance_to_polyline(np.array([[5.0, 2.0], [-3.0, 4.0], [12.0, 0.0]]), ROUTE)
    np.testing.assert_allclose(d, [2.0, 5.0, 2.0])  # beside the middle, 3-4-5 off the start, past the end
    np.testing.assert_allclose(distance_to_polyline(np.array([[3.0, 4.0]]), ROUTE[:1]), [5.0])


def test_a_collision_is_the_cause_whatever_else_happened():
    f = _failure([[0, 0], [1, 0]], stop="collision", kinds=["person", "static"], where=[(1.0, 0.1), (2, 0)])
    assert f.cause == "collision-person" and f.where_xy == (1.0, 0.1)


@pytest.mark.parametrize(("stop", "cause"), [("recovery failed: localization lost", "localization-lost"),
                                             ("stuck: every path blocked", "blocked")])
def test_the_agents_own_stops(stop, cause):
    f = _failure([[0, 0], [2, 0.5]], stop=stop)
    assert f.cause == cause and f.where_xy == (2.0, 0.5)


def test_a_stop_outside_the_radius_is_a_false_arrival():
    assert _failure([[0, 0], [8.5, 0]], stop="goal reached", final=1.5).cause == "false-arrival"
    with pytest.raises(ValueError, match="is a success"):
        _failure([[0, 0], [9.5, 0]], stop="goal reached", final=0.5)


def test_leaving_the_corridor_is_wandering_marked_where_it_left():
    off = CORRIDOR_M + 0.1
    f = _failure([[0, 0], [3, 0], [4, off], [5, off + 1], [6, 0]])
    assert f.cause == "wandered" and f.where_xy == (4.0, off)


def test_no_progress_over_the_last_twenty_seconds_is_a_stall():
    steps = int(20 / DT)  # 100 cycles
    trajectory = np.column_stack([np.r_[np.linspace(0, 6, 50), np.full(steps + 1, 6.0)], np.zeros(50 + steps + 1)])
    geodesic = 10.0 - trajectory[:, 0] + np.r_[np.zeros(50), 0.2 * np.sin(np.arange(steps + 1))]  # jitter < 0.5 m
    f = _failure(trajectory, geodesic)
    assert f.cause == "stalled" and f.where_xy == (6.0, 0.0)


def test_slow_but_steady_progress_is_the_step_limit():
    trajectory = np.column_stack([np.linspace(0, 6, 200), np.zeros(200)])
    assert _failure(trajectory, 10.0 - trajectory[:, 0]).cause == "step-limit"
