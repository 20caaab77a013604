import numpy as np
import pytest

from egonav.topomap import build_topomap, read_recording
from egonav.topomap.synthetic import polyline_poses, write_recording

# A 4 m × 2 m rectangular loop driven once (closing on itself), and a second drive straight across
# its middle from (2, 0) to (2, 2): both ends of the crossing coincide with nodes of the loop.
LOOP = [(0.0, 0.0), (4.0, 0.0), (4.0, 2.0), (0.0, 2.0), (0.0, 0.0)]
CROSSING = [(2.0, 0.0), (2.0, 2.0)]


@pytest.fixture(autouse=True, scope="session")
def _one_thread_per_test_worker():
    """Under pytest-xdist (``make test`` runs two workers on two cores), every worker and the processes it
    starts run one inference thread each, so that the workers do not oversubscribe the cores."""
    import os

    if os.environ.get("PYTEST_XDIST_WORKER"):
        import importlib.util

        from egonav.runtime import set_threads

        os.environ["EGONAV_THREADS"] = "1"
        if importlib.util.find_spec("torch"):
            import torch  # noqa: F401  (so that set_threads reaches it; training tests build torch models directly)
        set_threads(1)


@pytest.fixture(autouse=True, scope="session")
def _export_cache(tmp_path_factory):
    """ONNX exports of the session's tests go to a folder of their own, not the user's cache."""
    import os

    os.environ["EGONAV_CACHE_DIR"] = str(tmp_path_factory.mktemp("egonav-cache"))


@pytest.fixture
def loop_recording(tmp_path):
    """(images_dir, poses_csv, depth_dir) of the loop + crossing recording, frames every 5 cm."""
    return write_recording(tmp_path / "rec", [polyline_poses(LOOP, 0.05), polyline_poses(CROSSING, 0.05)])


@pytest.fixture
def loop_map(loop_recording):
    return build_topomap(read_recording(*loop_recording))


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def small_sim_episode(cache_dir, seed: int):
    """(agent, env, world, episode) of the full egonav preset on short episode ``seed`` with a 160×120 camera."""
    from egonav.agent import EgoNavAgent
    from egonav.bench.runner import RunOptions, find_episode
    from egonav.config import preset
    from egonav.sim.env import NavigationEnv
    from egonav.sim.robot import RobotConfig
    from egonav.vpr import make_descriptor

    robot = RobotConfig(width_px=160, height_px=120)
    options = RunOptions(cache_dir=str(cache_dir), robot=robot)
    config = preset("egonav")
    episode, world = find_episode("short", seed, options, make_descriptor(config.vpr))
    env = NavigationEnv(world.scene, episode, robot, renderer=world.renderer, free=world.free)
    return EgoNavAgent(config, robot.camera(), robot.mount()), env, world, episode
