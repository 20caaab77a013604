"""Fuzz harness: random bad observations, corrupt map folders and recordings, random configurations.

Properties: nothing but a documented input error escapes; the agent's command is always finite and is a
stop whenever the depth is unusable. The default run draws a few dozen cases per property (CI); the slow
run (``pytest -m slow``) draws thousands.
"""

import dataclasses
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from egonav.config import load_config
from egonav.observation import Command, Observation
from egonav.params import ConfigError
from egonav.registry import UnknownBackendError
from egonav.topomap import MapFormatError, RecordingError, load_topomap, read_recording, save_topomap
from tests.conftest import small_sim_episode

SMALL, LARGE = 40, 1200
UNUSABLE = ("nan", "inf", "zero", "negative", "millimetres", "huge")
USABLE = ("frame", "holes", "noise")


def _settings(examples: int):
    return settings(max_examples=examples, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------- observations


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The agent, the map, the episode and four real frames of it (driving straight)."""
    agent, env, world, episode = small_sim_episode(tmp_path_factory.mktemp("fuzz"), seed=2)
    frames = [env.reset()]
    for _ in range(3):
        frames.append(env.step(Command(0.3, 0.0))[0])
    return agent, world, episode, frames


def _depth(kind: str, real: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    shape = real.shape
    return {
        "frame": lambda: real,
        "holes": lambda: np.where(rng.random(shape) < 0.2, np.nan, real),
        "noise": lambda: np.clip(real + rng.normal(0, 0.02, shape), 0.1, None),
        "nan": lambda: np.full(shape, np.nan),
        "inf": lambda: np.full(shape, np.inf),
        "zero": lambda: np.zeros(shape),
        "negative": lambda: -np.abs(real),
        "millimetres": lambda: real * 1000.0,
        "huge": lambda: np.full(shape, 1e9),
    }[kind]().astype(np.float32)


def _rgb(kind: str, real: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return {"frame": real, "black": np.zeros_like(real), "white": np.full_like(real, 255),
            "noise": rng.integers(0, 256, real.shape, dtype=np.uint8)}[kind]


step_cases = st.lists(
    st.tuples(st.sampled_from(USABLE + UNUSABLE), st.sampled_from(("frame", "black", "white", "noise")),
              st.sampled_from((0.2, 0.2, 0.2, 0.0, -0.5, 3.0, float("nan"))), st.integers(0, 3)),
    min_size=1, max_size=6)


def _run_steps(scene, cases, seed: int) -> tuple[int, int]:
    """Run one episode of fuzzed steps; returns (steps, stops on unusable depth)."""
    agent, world, episode, frames = scene
    rng = np.random.default_rng(seed)
    agent.reset(world.topomap, episode.goal_node)
    time_s, stops = 0.0, 0
    for depth_kind, rgb_kind, dt, frame in cases:  # dt: regular, repeated, backwards, a jump, not a number
        time_s += dt
        real = frames[frame]
        obs = dataclasses.replace(real, depth=_depth(depth_kind, real.depth, rng), rgb=_rgb(rgb_kind, real.rgb, rng),
                                  time_s=time_s)
        command, trace = agent.step(obs)
        assert np.isfinite([command.v_mps, command.omega_radps]).all()
        if depth_kind in UNUSABLE:
            stops += 1
        assert depth_kind not in UNUSABLE or (command.v_mps, command.omega_radps) == (0.0, 0.0), trace.hold_reason
    return len(cases), stops


@pytest.fixture(scope="module")
def tally():
    """Counts of the fuzzed episodes, printed at the end (run with -s to see them)."""
    counts = {"episodes": 0, "steps": 0, "stops on unusable depth": 0}
    yield counts
    print("\nfuzzed observations: " + ", ".join(f"{v} {k}" for k, v in counts.items()) + ", 0 escapes")


def _tallied(scene, tally, cases, seed) -> None:
    steps, stops = _run_steps(scene, cases, seed)
    tally["episodes"] += 1
    tally["steps"] += steps
    tally["stops on unusable depth"] += stops


@_settings(SMALL)
@given(cases=step_cases, seed=st.integers(0, 2**16))
def test_fuzzed_observations_never_escape_and_stop_on_unusable_depth(scene, tally, cases, seed):
    _tallied(scene, tally, cases, seed)


@pytest.mark.slow
@_settings(LARGE)
@given(cases=step_cases, seed=st.integers(0, 2**16))
def test_fuzzed_observations_large(scene, tally, cases, seed):
    _tallied(scene, tally, cases, seed)


@_settings(SMALL)
@given(shape=st.sampled_from([(120, 160), (120, 161), (60, 80), (120,)]),
       dtype=st.sampled_from([np.float32, np.float64, np.uint16, np.int32]),
       rgb_channels=st.sampled_from([3, 1, 4]))
def test_malformed_observations_are_refused_when_built(scene, shape, dtype, rgb_channels):
    real = scene[3][0]
    assume(not (shape == real.depth.shape and dtype == np.float32 and rgb_channels == 3))
    depth = np.ones(shape, dtype=dtype)
    rgb = np.zeros((*real.rgb.shape[:2], rgb_channels), np.uint8)
    with pytest.raises(ValueError, match="must be"):
        Observation(rgb, depth, real.camera, real.mount, 0.0)


# ------------------------------------------------------------------------------------- maps and files

MAP_FILES = ("map.json", "nodes.csv", "views.csv", "edges.csv", "rgb", "depth")


@pytest.fixture(scope="module")
def saved_map(tmp_path_factory):
    from egonav.topomap import build_topomap
    from egonav.topomap.synthetic import polyline_poses, write_recording
    from tests.conftest import CROSSING, LOOP

    root = tmp_path_factory.mktemp("fuzzmap")
    recording = write_recording(root / "rec", [polyline_poses(LOOP, 0.1), polyline_poses(CROSSING, 0.1)])
    return save_topomap(build_topomap(read_recording(*recording)), root / "map"), recording


def _corrupt(path, how: str, data: bytes) -> None:
    if how == "delete":
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    elif how == "truncate":
        path.write_bytes(path.read_bytes()[: len(data) % max(path.stat().st_size, 1)])
    else:
        path.write_bytes(data)


@_settings(SMALL)
@given(target=st.sampled_from(MAP_FILES[:4]), how=st.sampled_from(("delete", "truncate", "garbage")),
       data=st.binary(max_size=200))
def test_a_corrupt_map_folder_is_a_map_format_error(saved_map, tmp_path_factory, target, how, data):
    source, _ = saved_map
    folder = tmp_path_factory.mktemp("m") / "map"
    shutil.copytree(source, folder)
    _corrupt(folder / target, how, data)
    try:
        load_topomap(folder)
    except MapFormatError:
        return
    assert how != "delete"  # a changed file may still parse (e.g. garbage that is valid CSV of the same rows)


@_settings(SMALL)
@given(text=st.text(alphabet="image,timestamp,x,y,yaw,depth,sequence\n0123456789.-e _abc/\"", max_size=300))
def test_a_random_poses_csv_is_a_recording_error(saved_map, tmp_path_factory, text):
    _, (images, _, depth) = saved_map
    csv = tmp_path_factory.mktemp("csv") / "poses.csv"
    csv.write_text(text)
    try:
        read_recording(images, csv, depth)
    except RecordingError:
        pass


config_values = st.recursive(st.none() | st.booleans() | st.integers(-10, 10) | st.floats(allow_nan=True)
                             | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
                             | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=6)
sections = st.sampled_from(["vpr", "localization", "prediction", "perception", "refinement", "planner", "safety",
                            "modulation", "topomap", "nonsense"])


@_settings(SMALL)
@given(data=st.dictionaries(sections, st.dictionaries(st.text(max_size=24) | st.sampled_from(
    ["j_max", "d_safe_m", "backend", "predictor", "window_ahead_nodes", "kind", "enabled"]), config_values,
    max_size=3), max_size=3))
def test_a_random_configuration_is_accepted_or_a_config_error(data):
    try:
        load_config(data)
    except (ConfigError, UnknownBackendError):
        pass
