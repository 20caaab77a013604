import json

import numpy as np
import pytest
from click.testing import CliRunner

from egonav.bench.metrics import summarise
from egonav.bench.report import write_reports
from egonav.cli import main


def _record(preset, level, success, spl, seed=0):
    return {"preset": preset, "predictor": "default", "level": level, "seed": seed, "dynamic": False,
            "lighting_shift": False, "success": success, "spl": spl, "success_radius_m": 1.0,
            "stage_ms": {"localization": 1.0, "prediction": 0.5, "perception": None, "refinement": None,
                         "planning": 2.0}}


def test_tables_count_and_average(tmp_path):
    records = [_record("egonav", "short", True, 0.8), _record("egonav", "short", False, 0.0, 1),
               _record("placenav", "short", True, 1.0)]
    assert summarise(records[:2])["sr"] == 50.0 and summarise(records[:2])["spl"] == pytest.approx(40.0)
    text = write_reports(records, tmp_path)
    assert "Table II" in text and "| egonav | 50.0 [" in text and "(n=2)" in text and "success radius 1 m" in text
    assert (tmp_path / "table2_main.csv").exists() and (tmp_path / "table6_latency.md").exists()
    assert "Table IV" in text  # placenav and egonav are both rows of the progressive ablation


def test_bench_cli_appends_resumes_and_reports(tmp_path):
    runner = CliRunner()
    args = ["bench", "--presets", "placenav", "--levels", "short", "--episodes", "1", "--workers", "1",
            "--out", str(tmp_path)]
    first = runner.invoke(main, args)
    assert first.exit_code == 0, first.output
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["preset"] == "placenav"
    again = runner.invoke(main, args)
    assert again.exit_code == 2 and "--resume" in again.output  # nothing already written is overwritten
    resumed = runner.invoke(main, args + ["--resume", "--seeds", "0,1"])
    assert resumed.exit_code == 0, resumed.output
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 1  # --episodes 1: seed 0 only, done
    with open(tmp_path / "results.jsonl", "a") as f:
        f.write('{"truncated": ')  # an interrupted write
    report = runner.invoke(main, ["report", str(tmp_path)])
    assert report.exit_code == 0, report.output
    assert (tmp_path / "plots" / "placenav_short_000.png").exists()


def test_bench_cli_rejects_unknown_names(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--presets", "teleport", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "unknown preset 'teleport'" in result.output


def test_demo_writes_its_figures_tables_and_the_viewers_recording(tmp_path):
    rrd = tmp_path / "demo.rrd"
    result = CliRunner().invoke(main, ["demo", "--out", str(tmp_path), "--viewer", "rerun", "--save", str(rrd)])
    assert result.exit_code == 0, result.output
    assert "per-stage latency" in result.output and "SPL" in result.output
    assert "running egonav+ " in result.output  # the headline preset unless --preset or the file names another
    for name in ("trajectory.png", "episode.gif", "step0_debug.png", "step0_refinement.png", "tables.md"):
        assert (tmp_path / name).exists(), name
    from rerun.chunk import RrdReader

    steps = int(result.output.split(" steps; SR")[0].rsplit(" in ", 1)[1])
    rows: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows["/camera/rgb"] == rows["/status"] == rows["/map/robot"] == steps
    assert {"/grid/w_star", "/planner/chosen", "/map/route", "/map/edges", "/camera/subgoal"} <= set(rows)


def test_bench_with_an_oracle_records_it_and_the_failure_cause(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--presets", "egonav", "--levels", "short", "--episodes", "1",
                                       "--workers", "1", "--oracle", "localization", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "results.jsonl").read_text())
    assert record["oracle"] == "localization" and "failure_cause" in record
    assert record["setup_s"] > 0  # the episode's scene, map and agent reset, timed
    assert (record["failure_cause"] is None) == record["success"]
    assert "egonav [oracle: localization]" in (tmp_path / "table2_main.md").read_text()


def test_the_failure_table_counts_causes_per_configuration_and_level(tmp_path):
    records = [{**_record("egonav", "short", False, 0.0, seed), "failure_cause": cause, "oracle": None}
               for seed, cause in enumerate(["stalled", "stalled", "false-arrival"])]
    records.append({**_record("egonav", "short", True, 0.9, 3), "failure_cause": None, "oracle": None})
    write_reports(records, tmp_path)
    rows = (tmp_path / "failures.csv").read_text().splitlines()
    assert rows[0].startswith("preset,level,n,success,collision-static")
    header, row = rows[0].split(","), rows[1].split(",")
    counts = dict(zip(header, row))
    assert (counts["n"], counts["success"], counts["stalled"], counts["false-arrival"], counts["wandered"]) == \
        ("4", "1", "2", "1", "0")


def test_report_rows_name_the_camera_effects():
    from egonav.bench.report import row_name

    record = {"preset": "egonav", "predictor": "default", "oracle": None, "camera_effects": True}
    assert row_name(record) == "egonav +camera-effects"
    assert row_name({**record, "camera_effects": False}) == "egonav"


def test_report_rows_name_the_odometry_noise_and_the_scene_set():
    from egonav.bench.report import row_name

    record = {"preset": "egonav+", "predictor": "default", "oracle": None, "odometry_noise": 1.0}
    assert row_name(record) == "egonav+"
    assert row_name({**record, "odometry_noise": 3.0}) == "egonav+ +odometry-noise×3"
    assert row_name({**record, "odometry_noise": None}) == "egonav+ +no-odometry"
    assert row_name({**record, "scenes": "tuning"}) == "egonav+ [tuning scenes]"
    assert row_name({"preset": "egonav", "predictor": "default"}) == "egonav"  # records from before odometry


def test_report_rows_name_the_predictor_and_the_descriptor_backend():
    from egonav.bench.report import row_name

    record = {"preset": "egonav", "predictor": "default", "oracle": None, "vpr": "vpr-sim"}
    assert row_name(record) == "egonav (vpr vpr-sim)"
    assert row_name({**record, "predictor": "gnm-sim"}) == "egonav (gnm-sim, vpr vpr-sim)"
    assert row_name({**record, "vpr": "default"}) == "egonav"


def test_the_vpr_option_overrides_the_configuration_and_refuses_an_unknown_backend():
    from egonav.bench.runner import EpisodeSpec, RunOptions

    resolved = EpisodeSpec("egonav+", "short", 0).resolved(RunOptions(vpr="thumbnail"))
    assert resolved.config.vpr.backend == "thumbnail"
    with pytest.raises(Exception, match="nope"):
        RunOptions(vpr="nope")


def test_the_localization_table_counts_losses_recoveries_and_match_error(tmp_path):
    records = [{**_record("egonav", "long", False, 0.0, 0), "failure_cause": "localization-lost", "recoveries": 3,
                "recoveries_succeeded": 2, "match_error_nodes": 4.0},
               {**_record("egonav", "long", True, 0.7, 1), "failure_cause": None, "recoveries": 1,
                "recoveries_succeeded": 1, "match_error_nodes": 1.0}]
    write_reports(records, tmp_path)
    row = (tmp_path / "localization.csv").read_text().splitlines()[1].split(",")
    assert row == ["egonav", "long", "2", "1 (50 %)", "4", "3", "2.50"]


def test_bench_cli_takes_the_odometry_noise_and_the_scene_set(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--presets", "egonav+", "--levels", "short", "--episodes", "1",
                                       "--workers", "1", "--odometry-noise", "off", "--scenes", "tuning",
                                       "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "results.jsonl").read_text())
    assert record["odometry_noise"] is None and record["scenes"] == "tuning" and record["scene"].endswith("-100")
    assert record["match_error_nodes"] is not None and "recoveries_succeeded" in record
    bad = CliRunner().invoke(main, ["bench", "--presets", "egonav", "--odometry-noise", "loud", "--out",
                                    str(tmp_path / "x")])
    assert bad.exit_code != 0 and "--odometry-noise" in bad.output


def test_a_cached_world_keeps_one_descriptor_file_per_backend(tmp_path):
    from egonav.bench.world import load_world
    from egonav.sim.robot import RobotConfig
    from egonav.vpr import VprConfig, make_descriptor

    hog, thumbnail = (make_descriptor(VprConfig(backend=name)) for name in ("hog", "thumbnail"))
    world = load_world("playroom", 0, RobotConfig(), hog, tmp_path)
    world.use_descriptors(thumbnail)
    assert world.topomap.descriptors.backend == thumbnail.name
    world.use_descriptors(hog)
    assert world.topomap.descriptors.backend == hog.name
    files = sorted(p.name for p in (tmp_path / "descriptors").glob("*.npy"))
    assert files == sorted(f"playroom-0-320x240-{b.name}.npy" for b in (hog, thumbnail))
    again = load_world("playroom", 0, RobotConfig(), thumbnail, tmp_path)  # from the cache, same vectors
    assert np.array_equal(again.topomap.descriptors.vectors,
                          thumbnail.describe([v.rgb for v in again.topomap.views]))
    world.renderer.close()
    again.renderer.close()


def _crowd_record(preset, people, success, seed, cause=None):
    return {**_record(preset, "medium", success, 1.0 if success else 0.0, seed), "dynamic": people > 0,
            "people": people, "collisions": int(cause is not None), "failure_cause": cause}


def test_the_density_table_counts_sr_and_collisions_per_crowd(tmp_path):
    from egonav.bench.report import people_of

    records = [_crowd_record("egonav", 0, True, 0), _crowd_record("egonav", 2, True, 0),
               _crowd_record("egonav", 2, False, 1, "collision-by-person"),
               _crowd_record("egonav", 4, False, 0, "collision-static"), _crowd_record("egonav", 4, True, 1)]
    text = write_reports(records, tmp_path)
    assert "| preset | 0 people | 2 people | 4 people |" in text
    row = next(line for line in text.splitlines() if line.startswith("| egonav |") and "people)" in line)
    cells = [c.strip() for c in row.split("|")[2:-1]]
    assert cells[1].startswith("50.0") and cells[1].endswith("1 collisions (1 with people)")
    assert cells[2].endswith("1 collisions (0 with people)")
    assert "dynamic (2 people)" in text  # Table VII keeps its two-person column
    assert people_of({"dynamic": True}) == 2 and people_of({"dynamic": False}) == 0  # records before --people


def test_bench_refuses_a_negative_crowd_and_two_different_ones(tmp_path):
    from egonav.bench.runner import RunOptions

    with pytest.raises(ValueError, match="people must be ≥ 0"):
        RunOptions(people=-1)
    assert RunOptions(people=4).dynamic and not RunOptions().dynamic
    result = CliRunner().invoke(main, ["bench", "--presets", "egonav", "--levels", "medium", "--dynamic", "--people",
                                       "4", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--dynamic is --people 2" in result.output
