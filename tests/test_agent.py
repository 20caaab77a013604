"""End-to-end: every preset drives a short episode in the simulator (a small version runs in CI)."""

import dataclasses

import numpy as np
import pytest

from egonav.agent import EgoNavAgent
from egonav.bench.runner import EpisodeSpec, RunOptions, run_episode
from egonav.config import PRESETS, missing_stages, preset
from egonav.sim.robot import RobotConfig
from egonav.trace import STAGES, Phase
from egonav.vpr import make_descriptor


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_is_implemented(name):
    assert missing_stages(preset(name)) == []


@pytest.fixture(scope="module")
def options(tmp_path_factory):
    return RunOptions(cache_dir=str(tmp_path_factory.mktemp("cache")), robot=RobotConfig(width_px=160, height_px=120))


@pytest.mark.parametrize("predictor", ["default", "gnm-sim"])
@pytest.mark.parametrize("name", list(PRESETS))
def test_each_preset_runs_a_short_episode(name, predictor, options):
    record = run_episode(EpisodeSpec(name, "short", 0), dataclasses.replace(options, predictor=predictor))
    assert record["predictor"] == predictor
    for key in ("preset", "level", "seed", "scene", "success", "spl", "path_length_m", "geodesic_m", "collisions",
                "steps", "stop_reason", "recoveries", "stage_ms"):
        assert key in record
    assert record["steps"] >= 1 and 0.0 <= record["spl"] <= 1.0
    assert record["stage_ms"]["localization"] is not None
    assert (record["stage_ms"]["refinement"] is not None) == preset(name).refinement.enabled
    stopped = record["stop_reason"] not in ("collision", "step limit")  # the agent stopped of its own accord
    assert record["success"] == (stopped and record["final_distance_m"] <= 1.0 and record["collisions"] == 0)


def _short_episode(name, options, **env_options):
    """(agent, env, first observation) of preset ``name`` on the short episode of seed 1."""
    from egonav.bench.runner import find_episode
    from egonav.sim.env import NavigationEnv

    config = preset(name)
    episode, world = find_episode("short", 1, options, make_descriptor(config.vpr))
    robot = options.robot
    env = NavigationEnv(world.scene, episode, robot, renderer=world.renderer, free=world.free, **env_options)
    agent = EgoNavAgent(config, robot.camera(), robot.mount())
    agent.reset(world.topomap, episode.goal_node)
    return agent, env, env.reset()


def test_agent_trace_holds_every_stage(options):
    agent, env, obs = _short_episode("egonav", options)
    traces = []
    for _ in range(5):
        command, trace = agent.step(obs)
        traces.append(trace)
        obs, _ = env.step(command)
    assert all(np.isfinite([t.command.v_mps, t.command.omega_radps]).all() for t in traces)
    trace = traces[-1]  # this episode's first cycles all track (the start is localized)
    assert trace.phase is Phase.TRACKING and not trace.done
    assert set(trace.stage_ms) == set(STAGES)
    assert trace.prediction is not None and trace.refinement is not None and trace.plan is not None
    assert trace.segmentation is not None and trace.grid is not None
    assert trace.params is not None and 0.0 <= trace.g_c <= 1.0


def test_egonav_plus_reports_a_pose_that_follows_the_robot_with_odometry(options):
    from egonav.sim.odometry import OdometryNoise

    agent, env, obs = _short_episode("egonav+", options, odometry=OdometryNoise())
    errors = []
    for _ in range(15):
        command, trace = agent.step(obs)
        assert trace.phase is Phase.TRACKING and trace.track.pose is not None
        errors.append(np.hypot(trace.track.pose.x - env.pose[0], trace.track.pose.y - env.pose[1]))
        obs, _ = env.step(command)
    assert env.path_length_m > 0.5 and max(errors) < 0.6  # the start is a map node within 0.05 m; then odometry


def test_an_arrival_check_once_begun_goes_on_where_the_track_falls_back(options):
    agent, env, obs = _short_episode("egonav+", options)
    make_tracker = agent.tracker_factory

    def at_goal_once(path, *args, **kwargs):  # the real tracker, claiming the goal node on its first cycle only
        tracker = make_tracker(path, *args, **kwargs)
        real_step, cycles = tracker.step, []

        def step(*step_args, **step_kwargs):
            track = real_step(*step_args, **step_kwargs)
            cycles.append(track)
            if len(cycles) > 1:
                return track
            goal = int(path[-1])
            return dataclasses.replace(track, m=len(path) - 1, matched_node=goal, reached_goal=True,
                                       matched_view=int(agent.topomap.views_of(goal)[0]))

        tracker.step = step
        return tracker

    agent.tracker_factory = at_goal_once
    command, first = agent.step(obs)
    assert first.track.reached_goal and first.arrival is not None and first.arrival.action != "stop"
    obs, _ = env.step(command)
    _, second = agent.step(obs)
    assert not second.track.reached_goal and second.arrival is not None  # the check goes on


def test_step_before_reset_and_bad_goal_are_refused(options):
    robot = options.robot
    agent = EgoNavAgent(preset("egonav"), robot.camera(), robot.mount())
    with pytest.raises(RuntimeError, match="reset"):
        agent.step(None)
    from egonav.bench.runner import find_episode
    from egonav.topomap import NodeNotInMapError

    _, world = find_episode("short", 0, options, make_descriptor(preset("egonav").vpr))
    with pytest.raises(NodeNotInMapError):
        agent.reset(world.topomap, 10**6)


def test_the_configured_predictor_is_built():
    from egonav.config import load_config
    from egonav.params import ConfigError
    from egonav.prediction import make_predictor

    pytest.importorskip("torch")
    camera = RobotConfig().camera()
    config = load_config({"prediction": {"predictor": "gnm-sim"}})
    predictor = make_predictor(config.prediction, camera)
    from egonav.prediction.gnm_sim import load_gnm_sim

    spacing = float(load_gnm_sim()[1]["metric_waypoint_spacing"])
    assert predictor.name == "gnm-sim" and predictor.config.metres_per_unit == pytest.approx(spacing)
    assert make_predictor(preset("egonav").prediction, camera).name == "map-poses"
    with pytest.raises(ConfigError, match="needs a checkpoint"):
        make_predictor(load_config({"prediction": {"predictor": "gnm"}}).prediction, camera)



def test_only_egonav_plus_avoid_hands_tracked_people_to_its_planner(options):
    from egonav.planner.avoidance import People

    for name, tracks in (("egonav+avoid", True), ("egonav+", False)):
        agent, env, obs = _short_episode(name, dataclasses.replace(options, people=2))
        for _ in range(5):
            command, trace = agent.step(obs)
            assert trace.plan is not None
            assert isinstance(trace.people, People) if tracks else trace.people is None
            obs, _ = env.step(command)


def test_the_falco_planner_plans_on_the_frame_and_what_it_remembers(options):
    agent, env, obs = _short_episode("egonav", options)
    for _ in range(3):
        command, trace = agent.step(obs)
        obs, _ = env.step(command)
    remembered = agent.obstacles.size
    assert remembered > 0
    plain, env, obs = _short_episode("placenav", options)  # GNM's own controller: no cloud, nothing remembered
    for _ in range(3):
        command, _ = plain.step(obs)
        obs, _ = env.step(command)
    assert plain.obstacles.size == 0
    agent.reset(agent.topomap, agent.goal)
    assert agent.obstacles.size == 0
