"""The sensor guard and the agent on bad sensors: hold still on unusable data, resume when it is valid again."""

import dataclasses

import numpy as np
import pytest

from egonav.check import DEFAULT_CAMERA, DEFAULT_MOUNT, synthetic_frame
from egonav.observation import Observation
from egonav.safety import SafetyConfig, SensorGuard, clean_depth, planning_view_mask
from tests.conftest import small_sim_episode

FRAME = synthetic_frame()


def _obs(t, depth=None, rgb=None):
    return Observation(FRAME.rgb if rgb is None else rgb, FRAME.depth if depth is None else depth,
                       DEFAULT_CAMERA, DEFAULT_MOUNT, t)


@pytest.fixture
def guard():
    return SensorGuard(SafetyConfig(), DEFAULT_CAMERA, DEFAULT_MOUNT, horizon_m=3.0)


def test_clean_depth_turns_every_invalid_reading_into_nan():
    depth = np.array([[1.0, 0.0, -2.0], [np.inf, np.nan, 3.0]], np.float32)
    cleaned = clean_depth(depth)
    np.testing.assert_array_equal(np.isnan(cleaned), [[False, True, True], [True, True, False]])
    valid = np.array([[1.0, np.nan]], np.float32)
    assert clean_depth(valid) is valid  # nothing to clean: no copy


def test_the_planning_view_is_the_floor_within_the_horizon():
    # the central ray looks 20° down from 0.88 m: it meets the floor 0.88 / tan 20° = 2.42 m ahead
    centre = (DEFAULT_CAMERA.height // 2, DEFAULT_CAMERA.width // 2)
    assert planning_view_mask(DEFAULT_CAMERA, DEFAULT_MOUNT, 2.5)[centre]
    assert not planning_view_mask(DEFAULT_CAMERA, DEFAULT_MOUNT, 2.3)[centre]
    assert not planning_view_mask(DEFAULT_CAMERA, DEFAULT_MOUNT, 100.0)[0].any()  # the top row looks up


def test_valid_frames_pass(guard):
    assert all(guard.check(_obs(0.2 * k, rgb=synthetic_frame(seed=k).rgb), moving=True) is None for k in range(5))


@pytest.mark.parametrize("invalid", [np.nan, 0.0, np.inf])
def test_no_depth_holds(guard, invalid):
    fault = guard.check(_obs(0.0, clean_depth(np.full_like(FRAME.depth, invalid))), moving=False)
    assert fault.kind == "depth-coverage" and "0% of the floor view" in fault.message


def test_half_the_floor_view_without_depth_is_the_threshold(guard):
    depth = FRAME.depth.copy()
    view = np.repeat(np.repeat(guard.view, 2, axis=0), 2, axis=1)
    rows = np.flatnonzero(view.any(axis=1))
    depth[rows[len(rows) // 3]:] = np.nan  # most of the floor view is near the bottom
    assert guard.check(_obs(0.0, depth), moving=False).kind == "depth-coverage"
    assert guard.check(_obs(0.2), moving=False) is None  # valid again: resumes


def test_millimetres_and_a_covered_lens_are_implausible(guard):
    assert "millimetres" in guard.check(_obs(0.0, FRAME.depth * 1000), moving=False).message
    assert "covered" in guard.check(_obs(0.2, np.full_like(FRAME.depth, 0.01)), moving=False).message


def test_identical_frames_while_moving_hold_after_the_timeout_until_the_image_changes(guard):
    faults = [guard.check(_obs(0.2 * k), moving=True) for k in range(7)]
    # frames 0..5 span 1.0 s: the sixth identical frame (t = 1.0 s) reaches the 1 s timeout
    assert faults[:5] == [None] * 5 and faults[5].kind == "frozen" and faults[6].kind == "frozen"
    assert guard.check(_obs(1.4), moving=False).kind == "frozen"  # stopped: still held (latched)
    assert guard.check(_obs(1.6, rgb=synthetic_frame(seed=9).rgb), moving=False) is None


def test_identical_frames_of_a_robot_that_stands_still_are_fine(guard):
    assert all(guard.check(_obs(0.2 * k), moving=False) is None for k in range(20))


def test_time_that_goes_backwards_or_jumps_holds_one_cycle(guard):
    rgb = [synthetic_frame(seed=k).rgb for k in range(5)]
    assert guard.check(_obs(1.0, rgb=rgb[0]), moving=True) is None
    assert guard.check(_obs(0.5, rgb=rgb[1]), moving=True).kind == "time-backwards"
    assert guard.check(_obs(0.7, rgb=rgb[2]), moving=True) is None
    assert guard.check(_obs(2.7, rgb=rgb[3]), moving=True).kind == "time"
    assert guard.check(_obs(2.9, rgb=rgb[4]), moving=True) is None


def test_an_old_observation_holds(guard):
    assert guard.check(_obs(1.0), moving=False, now_s=1.4) is None
    assert guard.check(_obs(1.2), moving=False, now_s=1.8).kind == "stale"


def test_a_camera_that_sees_no_floor_is_refused_at_construction():
    from egonav.geometry import CameraMount

    with pytest.raises(ValueError, match="sees no floor"):
        SensorGuard(SafetyConfig(), DEFAULT_CAMERA, CameraMount(height_m=0.88, pitch_down_deg=-60.0), 3.0)


# ------------------------------------------------------------------------------------- the agent


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    return small_sim_episode(tmp_path_factory.mktemp("safety"), seed=1)


def _drive(agent, env, world, ep, steps):
    agent.reset(world.topomap, ep.goal_node)
    obs, traces = env.reset(), []
    for _ in range(steps):
        command, trace = agent.step(obs)
        traces.append(trace)
        obs, _ = env.step(command)
    return obs, traces


def test_the_agent_stops_at_once_when_depth_drops_out_and_resumes_after(episode):
    from egonav.trace import Phase

    agent, env, world, ep = episode
    obs, traces = _drive(agent, env, world, ep, 8)
    assert traces[-1].command.v_mps > 0.05  # driving
    for k, invalid in enumerate((np.nan, 0.0, np.inf)):
        blind = dataclasses.replace(obs, depth=np.full_like(obs.depth, invalid), time_s=obs.time_s + 0.2 * (k + 1))
        command, trace = agent.step(blind)
        assert command.v_mps == 0.0 and command.omega_radps == 0.0
        assert trace.phase is Phase.HOLDING and "valid depth" in trace.hold_reason and not trace.done
    command, trace = agent.step(dataclasses.replace(obs, time_s=obs.time_s + 0.8))
    assert trace.phase is Phase.TRACKING and trace.hold_reason is None
    assert 0.0 <= command.v_mps <= agent.config.planner.max_accel_mps2 * agent.dt + 1e-9  # ramps up from rest


def test_depth_in_millimetres_never_moves_the_agent(episode):
    agent, env, world, ep = episode
    agent.reset(world.topomap, ep.goal_node)
    obs = env.reset()
    for k in range(10):
        mm = dataclasses.replace(obs, depth=obs.depth * 1000.0, time_s=0.2 * k)
        command, trace = agent.step(mm)
        assert (command.v_mps, command.omega_radps) == (0.0, 0.0) and "millimetres" in trace.hold_reason


def test_a_failed_reset_refuses_step_with_a_clear_error(episode):
    agent, env, world, ep = episode
    bad = world.topomap.with_descriptors(None)
    with pytest.raises(Exception, match="no descriptors"):
        agent.reset(bad, ep.goal_node)
    with pytest.raises(RuntimeError, match="last reset.*failed"):
        agent.step(env.reset())


def test_step_takes_an_observation(episode):
    agent, env, world, ep = episode
    agent.reset(world.topomap, ep.goal_node)
    with pytest.raises(TypeError, match="takes an Observation, got dict"):
        agent.step({"rgb": None})
