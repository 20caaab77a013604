"""Parameter sweeps: axes, points and their ids, the manifest, the ranking, the plot, and the command."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from egonav.bench import sweep as sweeps
from egonav.bench.sweep import GridAxis, parse_axis, sweep_manifest, sweep_points
from egonav.cli import main
from egonav.config import resolve_config
from egonav.params import ConfigError

COHER = GridAxis("refinement.lambda_coher", (1.0, 1.5, 2.0))
GAMMA = GridAxis("refinement.consistency_gamma", (0.1, 0.2))


def test_an_axis_reads_its_values_as_yaml_scalars():
    assert parse_axis("refinement.lambda_coher=1, 1.5,2") == GridAxis("refinement.lambda_coher", (1, 1.5, 2))
    assert parse_axis("refinement.use_safe=true,false").values == (True, False)
    assert parse_axis("localization.tracker=window,odometry").values == ("window", "odometry")


@pytest.mark.parametrize("text, message", [
    ("lambda_coher=1,2", "SECTION.KEY=V1,V2"), ("refinement.lambda_coher", "SECTION.KEY=V1,V2"),
    ("refinement.lambda_coher=1,,2", "an empty value"), ("refinement.lambda_coher=1,1", "given twice"),
    ("refinement.lambda_coher=[1,2]", "cannot read the value '\\[1'"),
    ("refinement.lambda_coher={a: 1}", "expected a number, a boolean or a name"),
])
def test_a_malformed_axis_is_refused_with_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_axis(text)


def test_the_points_are_the_product_of_the_axes_with_ids_that_do_not_change():
    base = resolve_config("egonav")
    points = sweep_points(base, [COHER, GAMMA])
    assert [tuple(p.values.values()) for p in points] == [(c, g) for c in (1.0, 1.5, 2.0) for g in (0.1, 0.2)]
    assert points[3].resolved.config.refinement.lambda_coher == 1.5
    assert points[3].resolved.config.refinement.consistency_gamma == 0.2
    assert points[3].id == f"egonav@{points[3].resolved.digest[:8]}" == points[3].resolved.name
    assert points[3].resolved.digest == base.digest  # Table III's own values: the base configuration itself
    assert [p.id for p in sweep_points(resolve_config("egonav"), [COHER, GAMMA])] == [p.id for p in points]
    assert len({p.id for p in points}) == 6


def test_a_sample_is_a_seeded_subset_in_product_order():
    base = resolve_config("egonav")
    full = [p.id for p in sweep_points(base, [COHER, GAMMA])]
    sample = [p.id for p in sweep_points(base, [COHER, GAMMA], sample=4, seed=7)]
    assert len(sample) == 4 and set(sample) <= set(full) and sample == sorted(sample, key=full.index)
    assert sample == [p.id for p in sweep_points(base, [COHER, GAMMA], sample=4, seed=7)]
    others = {tuple(p.id for p in sweep_points(base, [COHER, GAMMA], sample=4, seed=s)) for s in range(8)}
    assert len(others) > 1  # the seed decides the draw
    with pytest.raises(ValueError, match="between 1 and the grid's 6 points"):
        sweep_points(base, [COHER, GAMMA], sample=7)


def test_every_point_is_validated_before_anything_runs():
    base = resolve_config("egonav")
    with pytest.raises(ConfigError, match="unknown key"):
        sweep_points(base, [GridAxis("refinement.lambda_cohere", (1.0,))])
    with pytest.raises(ConfigError, match=r"got -1.0; allowed: a float in \[0.0, 100.0\]"):
        sweep_points(base, [GridAxis("refinement.lambda_coher", (1.0, -1.0))])
    with pytest.raises(ValueError, match="are the same configuration"):
        sweep_points(base, [GridAxis("refinement.lambda_coher", (1, 1.0))])
    with pytest.raises(ValueError, match="one axis"):
        sweep_points(base, [COHER, COHER])
    with pytest.raises(ValueError, match="at least one grid axis"):
        sweep_points(base, [])


def _records(point_id, successes, spl):
    return [{"preset": point_id, "success": s, "spl": spl if s else 0.0} for s in successes]


def _manifest():
    base = resolve_config("egonav")
    points = sweep_points(base, [GAMMA])
    return sweep_manifest(base, [GAMMA], points, None, 0), points


def test_the_ranking_orders_points_by_sr_then_spl_with_wilson_intervals():
    manifest, (low, high) = _manifest()
    records = _records(low.id, [True, False], 0.9) + _records(high.id, [True, False], 0.5)
    header, rows = sweeps.ranking(records + [{"preset": high.id, "lost": "its worker died 2 times"}], manifest)
    assert header == ["rank", "point", "refinement.consistency_gamma", "n", "SR % [95 %]", "SPL %"]
    assert rows[0] == ["1", low.id, "0.1", "2", "50.0 [9–91]", "45.0"]  # same SR: the higher SPL first
    assert rows[1][:4] == ["2", high.id, "0.2", "2"]  # the lost episode is not counted
    _, rows = sweeps.ranking(records + _records(high.id, [True, True], 0.5), manifest)
    assert rows[0][1] == high.id  # 3 of 4 beats 1 of 2


def test_the_plot_shows_sr_against_numeric_and_boolean_parameters(tmp_path):
    base = resolve_config("egonav")
    axes = [GAMMA, GridAxis("refinement.use_safe", (True, False))]
    points = sweep_points(base, axes)
    manifest = sweep_manifest(base, axes, points, None, 0)
    records = [r for i, p in enumerate(points) for r in _records(p.id, [i % 2 == 0, True], 0.7)]
    sweeps.save_sweep_plot(records, manifest, tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_the_manifest_is_kept_and_a_resume_of_another_sweep_is_refused(tmp_path):
    manifest, _ = _manifest()
    sweeps.write_manifest(tmp_path, manifest, resume=False)
    assert sweeps.read_manifest(tmp_path) == json.loads(json.dumps(manifest))
    sweeps.write_manifest(tmp_path, manifest, resume=True)  # the same sweep: continued
    with pytest.raises(FileExistsError, match="--resume"):
        sweeps.write_manifest(tmp_path, manifest, resume=False)
    with pytest.raises(ValueError, match="describes another sweep"):
        sweeps.write_manifest(tmp_path, {**manifest, "seed": 1}, resume=True)
    for broken in ("{", '{"axes": {}}', '{"axes": {}, "points": [{"id": "x"}]}'):
        (tmp_path / "sweep.json").write_text(broken)
        with pytest.raises(ValueError, match="is not a sweep manifest"):
            sweeps.read_manifest(tmp_path)


SWEEP = ["sweep", "--base", "placenav", "--grid", "localization.window_ahead_nodes=2,3", "--levels", "short",
         "--seeds", "0,3", "--episodes", "2", "--workers", "1"]


def test_a_sweep_killed_mid_run_resumes_and_reports_its_points(tmp_path):
    out = tmp_path / "sweep"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.Popen([sys.executable, "-m", "egonav.cli", *SWEEP, "--out", str(out)], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 240
    while not (results.exists() and results.read_text().count("\n") >= 1) and time.monotonic() < deadline:
        if run.poll() is not None:
            pytest.fail(f"the sweep ended (status {run.returncode}) before it wrote a record")
        time.sleep(0.2)
    run.send_signal(signal.SIGKILL)
    run.wait()
    written = results.read_text().splitlines()
    assert 1 <= len(written) < 4
    again = CliRunner().invoke(main, SWEEP + ["--out", str(out)])
    assert again.exit_code == 2 and "--resume" in again.output
    resumed = CliRunner().invoke(main, SWEEP + ["--out", str(out), "--resume"])
    assert resumed.exit_code == 0, resumed.output
    lines = results.read_text().splitlines()
    assert lines[:len(written)] == written  # nothing written is lost
    records = [json.loads(line) for line in lines]
    manifest = sweeps.read_manifest(out)
    assert sorted((r["preset"], r["seed"]) for r in records) == sorted(
        (p["id"], s) for p in manifest["points"] for s in (0, 3))
    assert "points ranked by SR" in resumed.output and (out / "sweep.png").exists()
    (out / "sweep_ranking.md").unlink()
    report = CliRunner().invoke(main, ["report", str(out), "--no-plots"])
    assert report.exit_code == 0, report.output
    assert "points ranked by SR" in report.output and (out / "sweep_ranking.md").exists()


def test_a_sweep_refuses_an_unknown_base_and_an_address_without_ray(tmp_path):
    result = CliRunner().invoke(main, ["sweep", "--base", "teleport", "--grid", "refinement.lambda_coher=1,2",
                                       "--out", str(tmp_path)])
    assert result.exit_code == 2 and "unknown preset 'teleport'" in result.output
    result = CliRunner().invoke(main, SWEEP + ["--address", "auto", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "it needs --executor ray" in result.output


@pytest.mark.slow
def test_a_two_by_two_sweep_on_three_medium_episodes_gives_the_same_records_on_ray_and_locally(tmp_path):
    pytest.importorskip("ray")
    args = ["sweep", "--base", "egonav", "--grid", "refinement.lambda_coher=1,2",
            "--grid", "refinement.consistency_gamma=0.1,0.2", "--levels", "medium", "--episodes", "3", "--workers", "2"]
    runs = {}
    for executor in ("local", "ray"):
        result = CliRunner().invoke(main, args + ["--executor", executor, "--out", str(tmp_path / executor)])
        assert result.exit_code == 0, result.output
        runs[executor] = sorted(({k: v for k, v in json.loads(line).items() if k not in ("stage_ms", "setup_s")}
                                 for line in (tmp_path / executor / "results.jsonl").read_text().splitlines()),
                                key=lambda r: (r["preset"], r["seed"]))
    assert len(runs["local"]) == 12 and runs["local"] == runs["ray"]
