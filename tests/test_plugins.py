"""A backend from another installed package is found through its entry point and used by `egonav bench`."""

import json
import os
import subprocess
import sys
from pathlib import Path

from egonav.check import check_predictor

PLUGIN = Path(__file__).resolve().parents[1] / "examples" / "plugin"


def _install_plugin(site: Path) -> dict[str, str]:
    """What `pip install examples/plugin` leaves for importlib.metadata: a dist-info with the entry point.
    Returns the environment that puts it (and the plugin's code) on the path."""
    info = site / "egonav_bearing-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: egonav-bearing\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text("[egonav.backends]\nbearing = egonav_bearing:register\n")
    path = os.pathsep.join([str(site), str(PLUGIN), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _egonav(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "egonav.cli", *args], env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_example_plugin_honours_the_predictor_protocol():
    sys.path.insert(0, str(PLUGIN))
    try:
        from egonav_bearing import BearingPredictor
    finally:
        sys.path.remove(str(PLUGIN))
    check_predictor(BearingPredictor())


def test_an_installed_plugin_is_listed_and_runs_in_the_benchmark_workers(tmp_path):
    env = _install_plugin(tmp_path / "site")
    listed = _egonav(env, "config", "backends")
    assert listed.returncode == 0, listed.stderr
    assert "bearing" in listed.stdout and "example plugin" in listed.stdout
    out = tmp_path / "run"
    run = _egonav(env, "bench", "--config", str(PLUGIN / "bearing.yaml"), "--levels", "short", "--episodes", "2",
                  "--workers", "2", "--out", str(out))
    assert run.returncode == 0, run.stderr[-2000:]
    records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["seed"] for r in records) == [0, 1]
    assert {r["preset"] for r in records} == {"bearing.yaml"} and len({r["config_hash"] for r in records}) == 1
    assert all(r["stage_ms"]["prediction"] is not None for r in records)
    assert "bearing.yaml" in (out / "table2_main.md").read_text()


def test_without_the_plugin_its_name_is_refused_in_one_line(tmp_path):
    run = _egonav({**os.environ}, "bench", "--config", str(PLUGIN / "bearing.yaml"), "--levels", "short",
                  "--out", str(tmp_path / "run"))
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "prediction.predictor" in run.stderr and "'bearing'" in run.stderr
    assert not (tmp_path / "run" / "results.jsonl").exists()
