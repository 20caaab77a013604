"""A recording that would give a misleading map is refused, naming the file and row."""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from egonav.cli import main
from egonav.topomap import RecordingError, read_recording
from egonav.topomap.io import read_depth
from egonav.topomap.synthetic import polyline_poses, write_recording


@pytest.fixture
def recording(tmp_path):
    return write_recording(tmp_path / "rec", [polyline_poses([(0.0, 0.0), (2.0, 0.0)], 0.1)])


def test_images_of_two_sizes_are_refused(recording):
    images, poses, depth = recording
    Image.new("RGB", (32, 24)).save(images / "s0_00005.png")
    with pytest.raises(RecordingError, match=r"row 7: image .*s0_00005\.png is 32×24, s0_00000\.png is 64×48"):
        read_recording(images, poses, None)


def test_a_pose_jump_is_refused_unless_allowed(recording):
    images, poses, depth = recording
    rows = poses.read_text().splitlines()
    fields = rows[8].split(",")
    fields[2] = "9.0"  # x of the 8th frame: 8.3 m from the 7th
    rows[8] = ",".join(fields)
    poses.write_text("\n".join(rows) + "\n")
    with pytest.raises(RecordingError, match=r"row 9: the pose jumps 8\.\d+ m .*--max-step-m"):
        read_recording(images, poses, depth)
    assert len(read_recording(images, poses, depth, max_step_m=10.0)[0]) == 21
    result = CliRunner().invoke(main, ["map", "build", "--images", str(images), "--poses", str(poses), "--out",
                                       str(poses.parent / "map"), "--max-step-m", "10"])
    assert result.exit_code == 0, result.output


def test_depth_in_the_wrong_unit_is_refused(tmp_path):
    np.save(tmp_path / "mm.npy", np.full((4, 4), 1500, np.uint16))
    with pytest.raises(ValueError, match="must be float metres, got uint16"):
        read_depth(tmp_path / "mm.npy")
    np.save(tmp_path / "mm_float.npy", np.full((4, 4), 1500.0, np.float32))
    with pytest.raises(ValueError, match="median depth 1500 m is implausible for metres"):
        read_depth(tmp_path / "mm_float.npy")
    Image.fromarray(np.full((4, 4), 150, np.uint8)).save(tmp_path / "eight.png")
    with pytest.raises(ValueError, match="must be 16-bit millimetres, got mode L"):
        read_depth(tmp_path / "eight.png")
    np.save(tmp_path / "m.npy", np.array([[1.5, 0.0], [np.inf, 2.0]], np.float64))
    np.testing.assert_array_equal(np.isnan(read_depth(tmp_path / "m.npy")), [[False, True], [True, False]])


def test_undecodable_files_are_one_line_errors(recording, tmp_path):
    images, poses, depth = recording
    (images / "s0_00003.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    result = CliRunner().invoke(main, ["map", "build", "--images", str(images), "--poses", str(poses), "--depth",
                                       str(depth), "--out", str(tmp_path / "map")])
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "row 5" in result.output and "s0_00003.png: not a readable image" in result.output


def test_building_a_map_decodes_only_the_frames_it_keeps(recording, monkeypatch):
    import egonav.topomap.recording as recording_module
    from egonav.topomap import MapBuildConfig, build_topomap

    images, poses, depth = recording
    decoded = []
    real = recording_module.read_rgb
    monkeypatch.setattr(recording_module, "read_rgb", lambda path: decoded.append(path.name) or real(path))
    sequences = read_recording(images, poses, depth)
    assert decoded == []  # reading checks headers only
    topomap = build_topomap(sequences, MapBuildConfig(node_spacing_m=0.5))
    assert len(sequences[0]) == 21 and len(decoded) == len(topomap.views) == 5  # frames every 0.1 m, kept every 0.5 m


def test_a_corrupt_image_of_a_kept_frame_names_its_row_when_the_map_is_built(recording):
    from egonav.topomap import build_topomap

    images, poses, depth = recording
    data = (images / "s0_00000.png").read_bytes()
    (images / "s0_00000.png").write_bytes(data[: len(data) // 2])  # truncated: the header still reads
    sequences = read_recording(images, poses, depth)
    with pytest.raises(RecordingError, match=r"row 2: .*s0_00000\.png"):
        build_topomap(sequences)
