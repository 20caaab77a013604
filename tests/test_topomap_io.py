import json
import shutil

import numpy as np
import pytest

from egonav.topomap import DescriptorSet, MapFormatError, load_topomap, save_descriptors, save_topomap
from egonav.topomap import io as topomap_io


@pytest.fixture
def saved(loop_map, tmp_path):
    return save_topomap(loop_map, tmp_path / "map")


def _header(folder):
    return json.loads((folder / "map.json").read_text())


def test_round_trip_keeps_everything(loop_map, saved):
    loaded = load_topomap(saved)
    np.testing.assert_array_equal(loaded.poses, loop_map.poses)
    np.testing.assert_array_equal(loaded.edges, loop_map.edges)
    np.testing.assert_array_equal(loaded.view_node, loop_map.view_node)
    for a, b in zip(loaded.views, loop_map.views):
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_allclose(a.depth, b.depth, atol=5e-4)  # millimetre PNG
        assert (a.sequence, a.frame, a.timestamp_s) == (b.sequence, b.frame, b.timestamp_s)
    assert loaded.descriptors is None


def test_descriptors_round_trip_and_replace_atomically(loop_map, saved, rng):
    first = DescriptorSet("thumbnail", rng.standard_normal((len(loop_map.views), 8)).astype(np.float32))
    save_descriptors(saved, first)
    second = DescriptorSet("thumbnail", rng.standard_normal((len(loop_map.views), 8)).astype(np.float32))
    save_descriptors(saved, second)
    loaded = load_topomap(saved)
    np.testing.assert_array_equal(loaded.descriptors.vectors, second.vectors)
    assert len(list(saved.glob("descriptors-*.npy"))) == 1  # the old file is removed


def test_crash_mid_write_leaves_old_map_intact(loop_map, saved, monkeypatch):
    before = load_topomap(saved)

    def crash(topomap, folder):
        (folder / "nodes.csv").write_text("node,x,y,yaw\n")
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(topomap_io, "_write_contents", crash)
    with pytest.raises(KeyboardInterrupt):
        save_topomap(loop_map, saved)
    after = load_topomap(saved)
    np.testing.assert_array_equal(after.poses, before.poses)
    assert not [p for p in saved.parent.iterdir() if p.name.startswith(".map")]  # no staging folder left


def test_refuses_to_replace_a_folder_that_is_not_a_map(loop_map, tmp_path):
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("...")
    with pytest.raises(FileExistsError, match="not an egonav map"):
        save_topomap(loop_map, tmp_path / "precious")
    assert (tmp_path / "precious" / "thesis.tex").exists()


def _set_header(folder, **changes):
    header = _header(folder)
    header.update(changes)
    (folder / "map.json").write_text(json.dumps(header))


def _truncate(path, keep_fraction=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep_fraction)])


CORRUPTIONS = {
    "missing folder": (lambda m: shutil.rmtree(m), "no such map folder"),
    "missing header": (lambda m: (m / "map.json").unlink(), r"map\.json: missing"),
    "corrupt header": (lambda m: (m / "map.json").write_text("{\"format\": "), "corrupt JSON"),
    "foreign header": (lambda m: (m / "map.json").write_text("{}"), "not an egonav map header"),
    "unknown version": (lambda m: _set_header(m, version=99), "unknown map format version 99"),
    "truncated nodes": (lambda m: _truncate(m / "nodes.csv"), r"nodes\.csv: .*(rows|wrong number|not a valid)"),
    "bad node value": (lambda m: (m / "nodes.csv").write_text(
        (m / "nodes.csv").read_text().replace("\n1,", "\n1,abc", 1)), r"nodes\.csv: row 3"),
    "dangling edge": (lambda m: ((m / "edges.csv").write_text((m / "edges.csv").read_text() + "0,9999\n"),
                                 _set_header(m, num_edges=_header(m)["num_edges"] + 1)),
        r"edge \(0, 9999\) refers to a node outside"),
    "missing image": (lambda m: (m / "rgb" / "000003.png").unlink(), r"000003\.png: missing \(view 3 rgb\)"),
    "truncated image": (lambda m: _truncate(m / "rgb" / "000004.png"), r"000004\.png: cannot be decoded"),
    "wrong image size": (lambda m: __import__("PIL.Image").Image.new("RGB", (10, 10)).save(m / "rgb" / "000005.png"),
                         r"000005\.png: image is \(10, 10, 3\)"),
    "wrong depth size": (lambda m: __import__("PIL.Image").Image.fromarray(np.ones((5, 5), np.uint16)).save(
        m / "depth" / "000002.png"), r"000002\.png: depth is \(5, 5\)"),
    "missing descriptors": (lambda m: _set_header(m, descriptors={"file": "d.npy", "backend": "x", "dim": 4}),
                            r"d\.npy: missing"),
    "descriptor shape": (lambda m: (np.save(m / "d.npy", np.zeros((3, 4), np.float32)),
                                    _set_header(m, descriptors={"file": "d.npy", "backend": "x", "dim": 4})),
                         r"shape \(3, 4\), expected \(\d+, 4\)"),
    "descriptor NaN": (lambda m: (np.save(m / "d.npy", np.full((_header(m)["num_views"], 4), np.nan, np.float32)),
                                  _set_header(m, descriptors={"file": "d.npy", "backend": "x", "dim": 4})),
                       "NaN"),
    "duplicate edge": (lambda m: ((m / "edges.csv").write_text((m / "edges.csv").read_text() + "1,0\n"),
                                  _set_header(m, num_edges=_header(m)["num_edges"] + 1)),
                       r"edge \(0, 1\) is listed more than once"),
    "view outside the folder": (lambda m: (m / "views.csv").write_text(
        (m / "views.csv").read_text().replace("rgb/000001.png", "../../etc/passwd", 1)),
        r"view 1 rgb path '\.\./\.\./etc/passwd' lies outside the map folder"),
    "not UTF-8": (lambda m: (m / "nodes.csv").write_bytes(b"\x80\x81"), r"nodes\.csv: not a readable UTF-8 CSV"),
    "view of missing node": (lambda m: (m / "views.csv").write_text(
        (m / "views.csv").read_text().replace("\n0,0,", "\n0,99999,", 1)), r"view 0 belongs to node 99999"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_corrupt_maps_fail_with_a_message_naming_the_problem(saved, case):
    corrupt, message = CORRUPTIONS[case]
    corrupt(saved)
    with pytest.raises(MapFormatError, match=message):
        load_topomap(saved)


def test_the_recording_cameras_intrinsics_round_trip_and_survive_new_descriptors(loop_map, tmp_path, rng):
    import dataclasses

    from egonav.geometry import PinholeCamera

    h, w = loop_map.views[0].rgb.shape[:2]
    camera = PinholeCamera(w, h, 50.5, 51.0, (w - 1) / 2, (h - 1) / 2)
    save_topomap(dataclasses.replace(loop_map, camera=camera), tmp_path / "m")
    assert load_topomap(tmp_path / "m").camera == camera
    vectors = rng.normal(size=(len(loop_map.views), 4)).astype(np.float32)
    save_descriptors(tmp_path / "m", DescriptorSet("test", vectors))
    assert load_topomap(tmp_path / "m").camera == camera
    with pytest.raises(ValueError, match="camera is"):
        dataclasses.replace(loop_map, camera=PinholeCamera(w + 1, h, 50.0, 50.0, 1.0, 1.0))


@pytest.mark.parametrize("camera, message", [
    ({"width": 10}, "exactly the fields"),
    ({"width": 1, "height": 1, "fx": "x", "fy": 1, "cx": 0, "cy": 0}, "finite numbers"),
    ({"width": 1, "height": 1, "fx": -1.0, "fy": 1, "cx": 0, "cy": 0}, "focal lengths"),
    ({"width": 999, "height": 1, "fx": 1.0, "fy": 1, "cx": 0, "cy": 0}, "the views are"),
])
def test_a_corrupt_camera_entry_is_named(saved, camera, message):
    header = json.loads((saved / "map.json").read_text())
    header["camera"] = camera
    (saved / "map.json").write_text(json.dumps(header))
    with pytest.raises(MapFormatError, match=message):
        load_topomap(saved)
