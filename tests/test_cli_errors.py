"""Bad files given to the command line: one line naming the file, exit status 2, no torch advice."""

import pytest
from click.testing import CliRunner

from egonav.cli import main

GARBAGE = bytes(range(256)) * 2


@pytest.fixture
def frame(tmp_path):
    import numpy as np
    from PIL import Image

    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(tmp_path / "rgb.png")
    np.save(tmp_path / "depth.npy", np.full((48, 64), 2.0, np.float32))
    return tmp_path / "rgb.png", tmp_path / "depth.npy"


def _one_line_error(result, *fragments):
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: ") and result.output.count("\n") == 1, result.output
    assert "weights_only" not in result.output and "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in result.output, result.output


@pytest.mark.parametrize("suffix", [".pth", ".ckpt", ".safetensors"])
def test_a_garbage_gnm_checkpoint(tmp_path, suffix):
    pytest.importorskip("torch")
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(GARBAGE)
    result = CliRunner().invoke(main, ["export", "gnm", "--checkpoint", str(path), "--out", str(tmp_path / "x.onnx")])
    _one_line_error(result, str(path), "not a readable")


def test_a_garbage_mixvpr_checkpoint(loop_map, tmp_path):
    pytest.importorskip("torch")
    from egonav.topomap import save_topomap

    save_topomap(loop_map, tmp_path / "map")
    (tmp_path / "bad.ckpt").write_bytes(GARBAGE)
    result = CliRunner().invoke(main, ["map", "describe", str(tmp_path / "map"), "--backend", "mixvpr",
                                       "--checkpoint", str(tmp_path / "bad.ckpt")])
    _one_line_error(result, "bad.ckpt", "not a readable torch checkpoint")


def test_a_garbage_onnx_segmenter(tmp_path, frame):
    pytest.importorskip("onnxruntime")
    (tmp_path / "bad.onnx").write_bytes(GARBAGE)
    rgb, depth = frame
    result = CliRunner().invoke(main, ["segment", "--backend", "onnx", "--checkpoint", str(tmp_path / "bad.onnx"),
                                       "--traversable-classes", "1", "--rgb", str(rgb), "--depth", str(depth),
                                       "--out", str(tmp_path / "out")])
    _one_line_error(result, "bad.onnx: not a readable ONNX model")


def test_a_garbage_onnx_predictor_fails_before_any_episode(tmp_path):
    pytest.importorskip("onnxruntime")
    (tmp_path / "bad.onnx").write_bytes(GARBAGE)
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["bench", "--presets", "egonav", "--levels", "short", "--episodes", "1",
                                       "--workers", "2", "--predictor", f"gnm-onnx:{tmp_path / 'bad.onnx'}",
                                       "--out", str(out)])
    _one_line_error(result, "bad.onnx: not a readable ONNX model")
    assert not (out / "results.jsonl").exists()


def test_an_undecodable_image_and_depth_file(tmp_path, frame):
    rgb, depth = frame
    (tmp_path / "bad.png").write_bytes(GARBAGE)
    result = CliRunner().invoke(main, ["segment", "--rgb", str(tmp_path / "bad.png"), "--depth", str(depth),
                                       "--out", str(tmp_path / "out")])
    _one_line_error(result, "bad.png: not a readable image")
    (tmp_path / "bad.npy").write_bytes(GARBAGE)
    result = CliRunner().invoke(main, ["segment", "--rgb", str(rgb), "--depth", str(tmp_path / "bad.npy"),
                                       "--out", str(tmp_path / "out")])
    _one_line_error(result, "bad.npy: not a readable .npy array")


def test_a_missing_config_file_and_an_unknown_predictor(tmp_path):
    _one_line_error(CliRunner().invoke(main, ["demo", "--config", str(tmp_path / "none.yaml"), "--out",
                                              str(tmp_path / "d")]), "cannot read", "none.yaml")
    result = CliRunner().invoke(main, ["demo", "--predictor", "teleport", "--out", str(tmp_path / "d")])
    _one_line_error(result, "unknown waypoint predictor 'teleport'")
    assert not (tmp_path / "d").exists()  # refused before the scene was built


def test_a_bad_option_value_is_one_line(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--episodes", "zero", "--out", str(tmp_path)], prog_name="egonav")
    _one_line_error(result, "egonav bench", "--episodes")


def test_a_duplicated_yaml_section_is_refused(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("planner:\n  speed_v0_mps: 0.3\nplanner:\n  kind: direct\n")
    _one_line_error(CliRunner().invoke(main, ["config", "show", "--config", str(path)]),
                    "key 'planner' is given twice (first on line 1)")


def test_a_non_positive_success_radius_is_refused(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--success-radius", "0", "--out", str(tmp_path / "r")])
    _one_line_error(result, "success radius must be > 0")


def test_empty_preset_and_level_lists_are_refused(tmp_path):
    _one_line_error(CliRunner().invoke(main, ["bench", "--presets", " , ", "--out", str(tmp_path)]), "--presets")
    _one_line_error(CliRunner().invoke(main, ["bench", "--levels", "", "--out", str(tmp_path)]), "one level")


def test_map_collect_refuses_an_unwritable_output_before_driving(tmp_path):
    (tmp_path / "file").write_text("")
    result = CliRunner().invoke(main, ["map", "collect", "--family", "bedroom", "--out", str(tmp_path / "file" / "m")])
    _one_line_error(result, "is a file, not a folder")
