import json

import yaml
from click.testing import CliRunner

from egonav.cli import main
from egonav.config import config_digest, load_config, preset
from egonav.params import config_to_mapping


def test_map_build_and_info(loop_recording, tmp_path):
    images, poses, depth = loop_recording
    out = tmp_path / "map"
    runner = CliRunner()
    result = runner.invoke(main, ["map", "build", "--images", str(images), "--poses", str(poses),
                                  "--depth", str(depth), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "2 sequence(s)" in result.output
    info = runner.invoke(main, ["map", "info", str(out)])
    assert info.exit_code == 0, info.output
    assert "components:  1 " in info.output
    assert "with depth" in info.output and "descriptors: none" in info.output


def test_map_build_reports_bad_csv(tmp_path):
    (tmp_path / "images").mkdir()
    (tmp_path / "poses.csv").write_text("image,x,y\n")
    result = CliRunner().invoke(main, ["map", "build", "--images", str(tmp_path / "images"),
                                       "--poses", str(tmp_path / "poses.csv"), "--out", str(tmp_path / "m")])
    assert result.exit_code == 2
    assert "missing column(s) ['timestamp', 'yaw']" in result.output


def test_map_info_reports_corrupt_map(tmp_path):
    (tmp_path / "m").mkdir()
    result = CliRunner().invoke(main, ["map", "info", str(tmp_path / "m")])
    assert result.exit_code == 2 and "map.json: missing" in result.output


def test_config_show_is_loadable_yaml(tmp_path):
    result = CliRunner().invoke(main, ["config", "show", "--preset", "placenav-falco"])
    assert result.exit_code == 0, result.output
    assert yaml.safe_load(result.output) == config_to_mapping(preset("placenav-falco"))
    (tmp_path / "c.yaml").write_text(result.output)
    assert load_config(tmp_path / "c.yaml") == preset("placenav-falco")


def test_config_show_rejects_bad_file(tmp_path):
    (tmp_path / "c.yaml").write_text("planner:\n  kind: teb\n")
    result = CliRunner().invoke(main, ["config", "show", "--config", str(tmp_path / "c.yaml")])
    assert result.exit_code == 2 and "planner.kind" in result.output


def _command_paths(group, prefix=()):
    yield prefix
    for name, command in getattr(group, "commands", {}).items():
        yield from _command_paths(command, (*prefix, name))


def test_every_command_has_help():
    runner = CliRunner()
    paths = list(_command_paths(main))
    assert ("config", "backends") in paths and ("export", "gnm-sim") in paths
    for path in paths:
        assert runner.invoke(main, [*path, "--help"]).exit_code == 0, path


def test_map_describe_and_vpr_embed(loop_recording, tmp_path):
    import numpy as np

    from egonav.topomap import load_topomap

    images, poses, depth = loop_recording
    out = tmp_path / "map"
    runner = CliRunner()
    assert runner.invoke(main, ["map", "build", "--images", str(images), "--poses", str(poses),
                                "--out", str(out)]).exit_code == 0
    result = runner.invoke(main, ["map", "describe", str(out), "--backend", "hog"])
    assert result.exit_code == 0, result.output
    topomap = load_topomap(out)
    assert topomap.descriptors.backend.startswith("hog") and topomap.descriptors.vectors.shape[0] == len(topomap.views)
    files = sorted(images.iterdir())[:3]
    emb = runner.invoke(main, ["vpr", "embed", "--backend", "hog", "--out", str(tmp_path / "d.npy"), *map(str, files)])
    assert emb.exit_code == 0, emb.output
    vectors = np.load(tmp_path / "d.npy")
    assert vectors.shape == (3, topomap.descriptors.dim) and vectors.dtype == np.float32
    np.testing.assert_allclose(vectors[0], topomap.descriptors.vectors[0], atol=1e-6)  # first view = first image
    bad = runner.invoke(main, ["map", "describe", str(out), "--backend", "mixvpr"])
    assert bad.exit_code == 2 and "--checkpoint" in bad.output


def test_config_show_prints_the_values_the_gnm_preset_runs_with():
    result = CliRunner().invoke(main, ["config", "show", "--preset", "gnm"])
    assert result.exit_code == 0, result.output
    shown = yaml.safe_load(result.output)
    localization = shown["localization"]
    assert localization["tracker"] == "temporal-distance" and not localization["filtering"]
    assert (localization["temporal_radius_nodes"], localization["close_threshold"]) == (4, 3.0)  # navigate.py's
    assert shown["prediction"]["predictor"] == "gnm-sim"
    assert "source: preset gnm (default 'window':" in result.output


def test_bench_runs_a_configuration_file_and_its_records_name_it(tmp_path):
    config = tmp_path / "slow.yaml"
    config.write_text("preset: placenav\nplanner:\n  speed_v0_mps: 0.4\n")
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["bench", "--config", str(config), "--levels", "short", "--episodes", "1",
                                       "--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    record = json.loads((out / "results.jsonl").read_text())
    assert record["preset"] == "slow.yaml"
    assert record["config_hash"] == config_digest(load_config(config)) != config_digest(preset("placenav"))


def test_a_user_error_is_one_line_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("refinement:\n  d_safe_m: -1\n")
    result = CliRunner().invoke(main, ["bench", "--config", str(bad), "--out", str(tmp_path / "run")])
    assert result.exit_code == 2 and isinstance(result.exception, SystemExit)
    assert result.output.count("\n") == 1 and result.output.startswith("error: config key 'refinement.d_safe_m'")
    assert not (tmp_path / "run" / "results.jsonl").exists()


def test_bench_refuses_duplicate_seeds_and_unknown_levels(tmp_path):
    runner = CliRunner()
    dup = runner.invoke(main, ["bench", "--seeds", "1,1", "--out", str(tmp_path)])
    assert dup.exit_code == 2 and "duplicate episode seeds" in dup.output
    level = runner.invoke(main, ["bench", "--levels", "far", "--out", str(tmp_path)])
    assert level.exit_code == 2 and "unknown level 'far'" in level.output


def test_every_command_module_stays_thin():
    from pathlib import Path

    import egonav.cli

    sizes = {p.name: len(p.read_text().splitlines()) for p in Path(egonav.cli.__file__).parent.glob("*.py")}
    assert max(sizes.values()) <= 250, sizes
