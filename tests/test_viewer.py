"""The rerun viewer: a recording saved to .rrd reads back with the entities of the steps logged."""

import collections

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from egonav.viz.rerun_view import ENTITIES, RerunViewer  # noqa: E402
from tests.conftest import small_sim_episode  # noqa: E402


def rows_per_entity(path):
    counts = collections.Counter()
    for chunk in RrdReader(path).stream():
        counts[chunk.entity_path.lstrip("/")] += chunk.num_rows
    return counts


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Twenty steps of a short simulator episode logged to an .rrd file."""
    folder = tmp_path_factory.mktemp("viewer")
    agent, env, world, episode = small_sim_episode(folder, seed=0)
    agent.reset(world.topomap, episode.goal_node)
    viewer = RerunViewer(save_path=folder / "run.rrd")
    viewer.start_episode(world.topomap, episode.goal_node)
    obs, steps = env.reset(), 20
    for _ in range(steps):
        command, trace = agent.step(obs)
        subgoal = None if trace.subgoal_node is None else world.topomap.views[world.topomap.views_of(trace.subgoal_node)[0]].rgb
        viewer.log_step(obs, trace, subgoal_rgb=subgoal, true_pose=env.pose,
                        route=None if agent.tracker is None else agent.tracker.path)
        obs, _ = env.step(command)
    viewer.close()
    return folder / "run.rrd", steps


def test_every_step_logs_the_camera_status_command_and_robot(recorded):
    path, steps = recorded
    counts = rows_per_entity(path)
    for entity in ("camera/rgb", "camera/depth", "status", "command/v", "command/omega", "map/robot", "map/matched"):
        assert counts[entity] == steps, (entity, counts)


def test_the_map_is_logged_once_and_the_stage_results_when_they_ran(recorded):
    counts = rows_per_entity(recorded[0])
    assert counts["map/edges"] == counts["map/nodes"] == counts["map/goal"] == 1
    for entity in ("grid/state", "grid/w_star", "grid/candidates", "planner/chosen", "camera/subgoal", "map/route"):
        assert 1 <= counts[entity] <= recorded[1], (entity, counts)
    assert set(counts) - {"__properties"} <= set(ENTITIES)


def test_the_depth_is_stored_in_millimetres(recorded):
    chunk = next(c for c in RrdReader(recorded[0]).stream() if c.entity_path == "/camera/depth")
    batch = chunk.to_record_batch()
    assert batch.column("DepthImage:meter").to_pylist()[0] == [1000.0]
    millimetres = np.frombuffer(bytes(batch.column("DepthImage:buffer").to_pylist()[0][0]), np.uint16)
    assert 300 < np.median(millimetres[millimetres > 0]) < 10_000  # a room's depths, 0.3–10 m


def test_a_viewer_needs_a_file_or_a_window():
    with pytest.raises(ValueError, match="somewhere to go"):
        RerunViewer()


def test_the_grid_is_drawn_forward_up():
    from types import SimpleNamespace

    from egonav.geometry import GridSpec
    from egonav.perception.birdseye import OBSTACLE, BirdsEyeGrid

    spec = GridSpec.covering(0.0, 1.0, -1.0, 1.0, 0.5)
    state = np.zeros(spec.shape, np.uint8)
    state[spec.shape[0] - 1, 0] = OBSTACLE  # far ahead, on the right (y = −1)
    grid = BirdsEyeGrid(spec, state, np.zeros(spec.shape), np.zeros(spec.shape))
    logged = []
    viewer = RerunViewer.__new__(RerunViewer)
    import rerun as rr

    viewer._rr = rr
    viewer.rec = SimpleNamespace(log=lambda path, item, **_: logged.append((path, item)))
    viewer._log_grid(SimpleNamespace(grid=grid, prediction=None, refinement=None))
    image = logged[0][1]
    pixels = np.asarray(image.buffer.as_arrow_array().to_pylist()[0], dtype=np.uint8).reshape(*spec.shape, 3)
    assert tuple(pixels[0, -1]) == (200, 60, 50)  # top row (forward), right column (right)
