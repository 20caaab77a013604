import yaml
from click.testing import CliRunner

from egonav.cli import main
from egonav.config import load_config, preset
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


def test_every_command_has_help():
    runner = CliRunner()
    for args in (["--help"], ["map", "--help"], ["map", "build", "--help"], ["map", "info", "--help"],
                 ["config", "show", "--help"], ["config", "presets", "--help"]):
        assert runner.invoke(main, args).exit_code == 0, args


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
