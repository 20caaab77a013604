"""The extension examples of docs/extending.md work: each backend passes its checker and drives an episode."""

import importlib.util
import sys
from pathlib import Path

import pytest

from egonav.bench.runner import EpisodeSpec, RunOptions, run_episode
from egonav.check import DEFAULT_CAMERA, DEFAULT_MOUNT, check_descriptor, check_segmenter
from egonav.config import load_config
from egonav.localization import TRACKERS
from egonav.perception import SEGMENTERS
from egonav.sim.robot import RobotConfig
from egonav.vpr import DESCRIPTORS

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_backends.py"


@pytest.fixture(scope="module")
def custom():
    spec = importlib.util.spec_from_file_location("custom_backends", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules["custom_backends"] = module  # the registry stores factories by import path
    spec.loader.exec_module(module)
    module.register()
    yield module
    DESCRIPTORS.unregister("colour-layout")
    TRACKERS.unregister("hysteresis")
    SEGMENTERS.unregister("floor-height")
    del sys.modules["custom_backends"]


def test_the_example_descriptor_and_segmenter_pass_their_checks(custom):
    check_descriptor(custom.ColourLayoutDescriptor())
    check_segmenter(custom.FloorHeightSegmenter(DEFAULT_CAMERA, DEFAULT_MOUNT))


def test_an_agent_runs_on_the_three_example_backends(custom, tmp_path):
    options = RunOptions(cache_dir=str(tmp_path), robot=RobotConfig(width_px=160, height_px=120))
    record = run_episode(EpisodeSpec("custom", "short", 0, load_config(custom.CONFIG)), options)
    assert record["steps"] > 1 and record["stage_ms"]["perception"] is not None
    assert record["stop_reason"] in ("goal reached", "goal reached (not registered)", "collision", "step limit",
                                     "stuck: every path blocked")


def test_the_robot_loop_example_reaches_its_goal_image(tmp_path, monkeypatch, capsys):
    """examples/robot_loop.py end to end: a recorded map, a goal image, the loop of README's example."""
    spec = importlib.util.spec_from_file_location("robot_loop", EXAMPLE.parent / "robot_loop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(sys, "argv", ["robot_loop.py", "--out", str(tmp_path)])
    module.main()
    out = capsys.readouterr().out
    assert "goal: node" in out and "confidence 1.00" in out
    distance = float(out.split("stopped: goal reached, ")[1].split(" m from the goal")[0])
    assert distance < 1.0
