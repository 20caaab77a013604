import re

import numpy as np
from click.testing import CliRunner

from egonav.bench.attribution import FAILURE_CAUSES
from egonav.cli import main
from egonav.topomap import load_topomap


def test_sim_families_lists_five():
    result = CliRunner().invoke(main, ["sim", "families"])
    assert result.exit_code == 0
    assert len(result.output.strip().splitlines()) >= 5 and "apartment" in result.output


def test_sim_preview_writes_topdown_and_views(tmp_path):
    result = CliRunner().invoke(main, ["sim", "preview", "--family", "bedroom", "--seed", "2", "--out", str(tmp_path),
                                       "--views", "2"])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "topdown.png" in names and "view1_labels.png" in names and "view0_depth_shaded.png" in names


def test_a_sim_preview_is_a_recording_that_builds_a_map(tmp_path):
    runner = CliRunner()
    assert runner.invoke(main, ["sim", "preview", "--family", "bedroom", "--seed", "2", "--out", str(tmp_path),
                                "--views", "3"]).exit_code == 0
    built = runner.invoke(main, ["map", "build", "--images", str(tmp_path), "--poses", str(tmp_path / "poses.csv"),
                                 "--depth", str(tmp_path), "--out", str(tmp_path / "map")])
    assert built.exit_code == 0, built.output
    topomap = load_topomap(tmp_path / "map")
    assert topomap.num_nodes == 3 and all(v.depth is not None for v in topomap.views)
    assert 0.3 < float(np.nanmedian(topomap.views[0].depth)) < 10.0  # metres, read back from millimetres


def test_map_collect_writes_a_loadable_map(tmp_path):
    result = CliRunner().invoke(main, ["map", "collect", "--family", "playroom", "--seed", "1", "--out",
                                       str(tmp_path / "m"), "--lighting", "shifted"])
    assert result.exit_code == 0, result.output
    assert load_topomap(tmp_path / "m").num_nodes > 20


def test_unknown_family_is_refused():
    result = CliRunner().invoke(main, ["map", "collect", "--family", "castle", "--out", "x"])
    assert result.exit_code == 2 and "castle" in result.output


def test_a_recorded_bag_builds_the_map_of_the_direct_tour_and_draws_it(tmp_path):
    """The bedroom's mapping tour as an MCAP bag with TF poses: the same nodes and edges as the tour collected
    directly, its views within a JPEG's error, the camera stored; then drawn."""
    runner = CliRunner()
    bag = tmp_path / "tour"
    recorded = runner.invoke(main, ["sim", "record", "--family", "bedroom", "--seed", "2", "--out", str(bag),
                                    "--storage", "mcap", "--poses", "tf", "--compressed"])
    assert recorded.exit_code == 0, recorded.output
    built = runner.invoke(main, ["map", "build", "--bag", str(bag), "--pose-frame", "map", "--base-frame", "base_link",
                                 "--out", str(tmp_path / "from-bag")])
    assert built.exit_code == 0, built.output
    assert "0 without depth" in built.output and "0 outside the poses' time span" in built.output
    assert runner.invoke(main, ["map", "collect", "--family", "bedroom", "--seed", "2", "--out",
                                str(tmp_path / "direct")]).exit_code == 0
    from_bag, direct = load_topomap(tmp_path / "from-bag"), load_topomap(tmp_path / "direct")
    assert np.array_equal(from_bag.edges, direct.edges) and np.abs(from_bag.poses - direct.poses).max() < 1e-6
    assert max(np.abs(a.rgb.astype(int) - b.rgb).mean() for a, b in zip(from_bag.views, direct.views)) < 4.0
    assert from_bag.camera is not None and direct.camera is None
    shown = runner.invoke(main, ["map", "show", str(tmp_path / "from-bag"), "--out", str(tmp_path / "map.png")])
    assert shown.exit_code == 0, shown.output
    assert (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"


def test_navigate_finds_the_goal_image_drives_there_and_saves_the_recording(tmp_path):
    """A map collected in the bedroom, a goal photograph taken from it, six nodes from the start: the command
    resolves the image to its node, drives the episode, reports its outcome with the cause of a failure, and
    saves the recording. (The episode itself succeeds, in 36 steps; with the obstacle memory before a point
    within the clearance of the robot stopped blocking every path it failed, "wandered": docs/benchmark.md,
    "Cornered".)"""
    runner = CliRunner()
    assert runner.invoke(main, ["map", "collect", "--family", "bedroom", "--seed", "2", "--out",
                                str(tmp_path / "m")]).exit_code == 0
    topomap = load_topomap(tmp_path / "m")
    goal = int(topomap.shortest_path(0, topomap.num_nodes // 3)[6])
    from PIL import Image

    Image.fromarray(topomap.views[topomap.views_of(goal)[0]].rgb).save(tmp_path / "goal.png")
    result = runner.invoke(main, ["navigate", "--map", str(tmp_path / "m"), "--scene", "bedroom:2", "--goal-image",
                                  str(tmp_path / "goal.png"), "--preset", "egonav", "--predictor", "map-poses",
                                  "--viewer", "rerun", "--save", str(tmp_path / "run.rrd")])
    assert result.exit_code == 0, result.output
    assert f"goal image → node {goal} " in result.output and "confidence 1.00" in result.output
    outcome = re.search(rf"node 0 → {goal}: (SUCCESS \(goal reached\)|FAILURE, cause ([a-z-]+) )", result.output)
    assert outcome is not None, result.output
    assert outcome.group(2) is None or outcome.group(2) in FAILURE_CAUSES
    assert (tmp_path / "run.rrd").stat().st_size > 0


def test_navigate_refuses_a_scene_it_does_not_know_and_a_missing_goal(tmp_path):
    runner = CliRunner()
    assert runner.invoke(main, ["map", "collect", "--family", "bedroom", "--seed", "2", "--out",
                                str(tmp_path / "m")]).exit_code == 0
    bad_scene = runner.invoke(main, ["navigate", "--map", str(tmp_path / "m"), "--scene", "castle:1", "--goal", "3"])
    assert bad_scene.exit_code == 2 and "FAMILY:SEED" in bad_scene.output
    no_goal = runner.invoke(main, ["navigate", "--map", str(tmp_path / "m"), "--scene", "bedroom:2"])
    assert no_goal.exit_code == 2 and "--goal NODE or --goal-image" in no_goal.output
    other_scene = runner.invoke(main, ["navigate", "--map", str(tmp_path / "m"), "--scene", "corridor:0", "--goal",
                                       "5", "--predictor", "map-poses", "--vpr", "hog"])
    assert other_scene.exit_code == 2 and "free space" in other_scene.output
