import pickle

import numpy as np
import yaml
from click.testing import CliRunner
from PIL import Image

from egonav.cli import main
from egonav.sim.dataset import DATASET_SEED_BASE, FRAME_RATE_HZ


def test_export_writes_the_gnm_layout_and_resumes(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["dataset", "export", "--scenes", "1", "--per-scene", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    folder = tmp_path / f"playroom{DATASET_SEED_BASE}_0"
    with open(folder / "traj_data.pkl", "rb") as f:
        data = pickle.load(f)
    position, yaw = data["position"], data["yaw"]
    assert position.ndim == 2 and position.shape[1] == 2 and yaw.shape == (len(position),)
    frames = sorted(folder.glob("*.jpg"), key=lambda p: int(p.stem))
    assert len(frames) == len(position) and frames[0].name == "0.jpg"
    with Image.open(frames[0]) as img:
        assert img.size == (160, 120)
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    assert 0.2 / FRAME_RATE_HZ - 0.02 <= np.median(steps) <= 0.6 / FRAME_RATE_HZ + 0.02  # 0.2–0.6 m/s at 4 Hz
    info = yaml.safe_load((tmp_path / "dataset.yaml").read_text())
    assert info["metric_waypoint_spacing"] > 0 and info["trajectories"] == 1
    stamp = (folder / "traj_data.pkl").stat().st_mtime_ns
    again = runner.invoke(main, ["dataset", "export", "--scenes", "1", "--per-scene", "1", "--out", str(tmp_path)])
    assert again.exit_code == 0 and (folder / "traj_data.pkl").stat().st_mtime_ns == stamp  # kept, not redone
    assert not list(tmp_path.glob(".*writing"))
