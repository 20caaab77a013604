"""vpr-sim: the place-recognition dataset, the loss and its mining, training, export and the backend."""

import csv
import json
import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from PIL import Image

from egonav.cli import main
from egonav.sim.dataset import DATASET_SEED_BASE
from egonav.sim.vpr_dataset import VprSampling, room_of, sample_views

torch = pytest.importorskip("torch")

from egonav.vpr.training import VprTrainConfig, draw_places, multi_similarity_loss, pair_masks  # noqa: E402


class _AllFree:
    def is_free(self, xy):
        return True


def test_views_stay_within_the_sampling_ranges_and_image_0_is_the_tour_pose():
    tour = np.column_stack([np.arange(0, 5, 0.25), np.zeros(20), np.zeros(20)])
    rows = sample_views(tour, _AllFree(), np.random.default_rng(0), VprSampling())
    assert {r["place"] for r in rows} == set(range(5))  # a place every metre of the 4.75 m tour
    for r in rows:
        centre = tour[int(round(r["place"] / 0.25))]
        if r["image"] == 0:
            assert (r["x"], r["y"], r["yaw"], r["lighting_mix"]) == (centre[0], centre[1], 0.0, 0.0)
        assert abs(r["y"] - centre[1]) <= 0.5 and abs(r["x"] - centre[0]) <= 0.15 + 1e-9
        assert abs(math.degrees(r["yaw"])) <= 30.0 and abs(r["lateral_m"] - r["y"]) < 1e-9


def test_places_follow_the_spacing():
    tour = np.column_stack([np.arange(0, 5, 0.25), np.zeros(20), np.zeros(20)])
    rows = sample_views(tour, _AllFree(), np.random.default_rng(0), VprSampling(place_spacing_m=0.5))
    centres = sorted({r["place"]: r["x"] for r in rows if r["image"] == 0}.items())
    assert [x for _, x in centres] == [0.5 * k for k in range(10)]


def test_places_are_drawn_as_runs_of_consecutive_places_each_once():
    places = np.arange(100, 140)
    chosen = draw_places(places, VprTrainConfig(places_per_scene=12, run_length=4), np.random.default_rng(3))
    assert len(chosen) == len(set(chosen.tolist())) <= 12
    starts = [p for p in chosen if p - 1 not in chosen]
    assert all(p + k in chosen for p in starts for k in range(1, 4) if p + k < 140)
    assert draw_places(np.arange(3), VprTrainConfig(places_per_scene=8, run_length=4),
                       np.random.default_rng(0)).tolist() == [0, 1, 2]  # a scene shorter than a run: all of it


def test_single_places_are_drawn_as_a_plain_sample_without_replacement():
    places = np.arange(100, 160)
    expected = np.random.default_rng(5).choice(places, size=8, replace=False)
    assert draw_places(places, VprTrainConfig(), np.random.default_rng(5)).tolist() == expected.tolist()


def test_a_view_that_would_not_fit_is_moved_back_to_the_tour():
    class Nowhere:
        def is_free(self, xy):
            return False

    rows = sample_views(np.array([[1.0, 2.0, 0.5]]), Nowhere(), np.random.default_rng(0), VprSampling())
    assert all((r["x"], r["y"]) == (1.0, 2.0) for r in rows)


def test_room_of_names_the_first_rectangle_holding_a_point():
    class Rooms:
        rooms = np.array([[0, 0, 2, 2], [2, 0, 4, 2]])

    assert room_of(Rooms(), np.array([[1, 1], [3, 1], [5, 5]])).tolist() == [0, 1, -1]


def _masks(xy, yaw_deg, scene=(0, 0), room=(0, 0)):
    return pair_masks(torch.tensor(scene), torch.tensor(xy, dtype=torch.float32),
                      torch.tensor(np.radians(yaw_deg), dtype=torch.float32), torch.tensor(room), VprTrainConfig())


@pytest.mark.parametrize("xy, yaw, scene, room, expected", [
    ([[0, 0], [0.5, 0]], [0, 30], (0, 0), (0, 0), "positive"),   # exactly at 0.5 m and 30°: positive
    ([[0, 0], [0.4, 0]], [0, 45], (0, 0), (0, 0), "neither"),    # turned too far, too near to be a negative
    ([[0, 0], [2.01, 0]], [0, 0], (0, 0), (0, 0), "negative"),   # beyond 2 m
    ([[0, 0], [0.1, 0]], [0, 0], (0, 1), (0, 0), "negative"),    # another scene
    ([[0, 0], [1.5, 0]], [0, 0], (0, 0), (0, 1), "negative"),    # another room, beyond the 1 m guard
    ([[0, 0], [0.8, 0]], [0, 0], (0, 0), (0, 1), "neither"),     # a step either side of a doorway
    ([[0, 0], [0.2, 0]], [179, -179], (0, 0), (0, 0), "positive"),  # headings wrap around ±180°
])
def test_pairs_are_labelled_by_pose(xy, yaw, scene, room, expected):
    positive, negative = _masks(xy, yaw, scene, room)
    got = "positive" if positive[0, 1] else "negative" if negative[0, 1] else "neither"
    assert got == expected and not positive[0, 0] and bool(positive[0, 1]) == bool(positive[1, 0])


_POSITIVE = torch.tensor([[False, True, False], [True, False, False], [False, False, False]])
_NEGATIVE = torch.tensor([[False, False, True], [False, False, True], [True, True, False]])


def test_multi_similarity_loss_hand_value():
    # S01 = 0.6 (positive), S02 = 0.8 (negative), S12 = 0.48 (negative). Anchor 0 keeps both pairs
    # (0.8 + 0.1 > 0.6 and 0.6 − 0.1 < 0.8); anchor 1 keeps none (0.48 + 0.1 < 0.6, 0.6 − 0.1 > 0.48);
    # anchor 2 has no positive, so it keeps nothing. The loss is anchor 0's.
    d = torch.tensor([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [0.8, 0.0, 0.6]])
    expected = math.log(1 + math.exp(-0.6)) + math.log(1 + math.exp(50 * 0.8)) / 50
    assert float(multi_similarity_loss(d, _POSITIVE, _NEGATIVE, VprTrainConfig())) == pytest.approx(expected, rel=1e-5)


def test_multi_similarity_loss_is_zero_when_the_miner_keeps_no_pair():
    # S01 = 0.8 (positive) is well above S02 = 0.6 and S12 = 0.48 (negatives): nothing is hard
    d = torch.tensor([[1.0, 0.0, 0.0], [0.8, 0.6, 0.0], [0.6, 0.0, 0.8]])
    assert float(multi_similarity_loss(d, _POSITIVE, _NEGATIVE, VprTrainConfig())) == 0.0


def test_export_vpr_writes_places_as_folders_and_resumes(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["dataset", "export-vpr", "--scenes", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    folder = tmp_path / f"playroom{DATASET_SEED_BASE}"
    with open(folder / "images.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    info = yaml.safe_load((tmp_path / "dataset.yaml").read_text())
    assert info["name"] == "egonav_vpr" and info["images"] == len(rows) and info["places"] * 4 == len(rows)
    first = rows[0]
    with Image.open(folder / f"{int(first['place']):04d}" / f"{first['image']}.jpg") as img:
        assert img.size == (320, 240)
    stamp = (folder / "images.csv").stat().st_mtime_ns
    again = runner.invoke(main, ["dataset", "export-vpr", "--scenes", "1", "--out", str(tmp_path)])
    assert again.exit_code == 0 and (folder / "images.csv").stat().st_mtime_ns == stamp
    assert not list(tmp_path.glob(".*writing"))


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    """Two scenes of three places, four random-texture images each (no renderer)."""
    root = tmp_path_factory.mktemp("vpr-data")
    rng = np.random.default_rng(0)
    for s in range(2):
        folder = root / f"playroom{s}"
        rows = []
        for place in range(3):
            (folder / f"{place:04d}").mkdir(parents=True)
            for k in range(4):
                Image.fromarray(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)).save(
                    folder / f"{place:04d}" / f"{k}.jpg")
                rows.append({"place": place, "image": k, "x": 3.0 * place + 0.1 * k, "y": 0.0, "yaw": 0.0,
                             "room": 0, "lateral_m": 0.0, "yaw_offset_deg": 0.0, "lighting_mix": 0.0, "people": 0})
        with open(folder / "images.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    (root / "dataset.yaml").write_text(yaml.safe_dump({"name": "egonav_vpr"}))
    return root


def test_training_resumes_and_the_export_runs_identically_in_both_runtimes(tiny_dataset, tmp_path):
    pytest.importorskip("onnxruntime")
    from egonav.vpr import VprConfig, make_descriptor
    from egonav.vpr.training import train_vpr

    checkpoint = tmp_path / "vpr.pt"
    train_vpr(tiny_dataset, checkpoint, VprTrainConfig(epochs=1, scenes_per_batch=2, places_per_scene=3), log=lambda m: None)
    assert torch.load(checkpoint, weights_only=True)["epoch"] == 0
    logs = []
    train_vpr(tiny_dataset, checkpoint, VprTrainConfig(epochs=2, scenes_per_batch=2, places_per_scene=3), log=logs.append)
    assert any("resuming" in m for m in logs) and torch.load(checkpoint, weights_only=True)["epoch"] == 1
    weights = tmp_path / "vpr_sim.safetensors"
    result = CliRunner().invoke(main, ["export", "vpr-sim", "--checkpoint", str(checkpoint), "--out", str(weights)])
    assert result.exit_code == 0, result.output
    images = list(np.random.default_rng(1).integers(0, 256, (3, 240, 320, 3), dtype=np.uint8))
    by_torch = make_descriptor(VprConfig(backend="vpr-sim", checkpoint=str(weights), runtime="torch"))
    by_onnx = make_descriptor(VprConfig(backend="vpr-sim", checkpoint=str(weights), runtime="onnxruntime"))
    a, b = by_torch.describe(images), by_onnx.describe(images)
    assert (by_torch.runtime, by_onnx.runtime) == ("torch", "onnxruntime") and a.shape == (3, 256)
    assert np.abs(a - b).max() < 1e-4 and np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-5)


def test_the_training_command_passes_its_sampling_and_pair_options_on(tiny_dataset, tmp_path):
    checkpoint = tmp_path / "vpr.pt"
    result = CliRunner().invoke(main, ["train", "vpr", "--data", str(tiny_dataset), "--out", str(checkpoint), "--epochs", "1",
                                       "--batch", "3", "--run", "2", "--negative-radius", "1.5"])
    assert result.exit_code == 0, result.output
    config = torch.load(checkpoint, weights_only=True)["config"]
    assert (config["places_per_scene"], config["run_length"], config["negative_radius_m"]) == (3, 2, 1.5)


def test_a_file_that_is_not_vpr_sim_weights_is_refused_by_name(tmp_path):
    from safetensors.torch import save_file

    from egonav.checkpoints import CheckpointError
    from egonav.vpr.vpr_sim import load_vpr_sim

    other = tmp_path / "other.safetensors"
    save_file({"w": torch.zeros(2)}, str(other), metadata={"model": "gnm"})
    with pytest.raises(CheckpointError, match="not a vpr-sim weights file"):
        load_vpr_sim(other)
    with pytest.raises(CheckpointError, match="missing"):
        load_vpr_sim(tmp_path / "absent.safetensors")


def test_preprocessing_averages_2x2_blocks_of_a_320x240_image():
    from egonav.vpr.vpr_sim import preprocess

    img = np.zeros((240, 320, 3), np.uint8)
    img[0, 0] = 200  # one bright pixel of the top-left 2×2 block: the block's mean is 50
    x = preprocess([img])
    assert x.shape == (1, 3, 120, 160)
    expected = (50 / 255 - 0.485) / 0.229
    assert x[0, 0, 0, 0] == pytest.approx(expected, abs=1e-2) and x[0, 0, 0, 1] == pytest.approx(-0.485 / 0.229, abs=1e-5)


def test_cli_evaluates_backends_on_the_same_queries_and_writes_json(tmp_path):
    out = tmp_path / "recall.json"
    result = CliRunner().invoke(main, ["evaluate", "vpr", "--backend", "hog,thumbnail", "--families", "playroom",
                                       "--seeds", "5000", "--offset", "0.3", "--yaw", "20", "--json", str(out)])
    assert result.exit_code == 0, result.output
    records = json.loads(out.read_text())
    assert {(r["backend"], r["mode"]) for r in records} == {(b, m) for b in ("hog", "thumbnail")
                                                           for m in ("single", "window", "sequence")}
    for r in records:
        recall = r["recall_at_1"]
        assert 0 <= recall["exact"] <= recall["pm1"] <= recall["pm2"] <= 1 and r["queries"] > 0
    assert "| hog |" in result.output


def test_the_shipped_model_passes_the_descriptor_check_in_both_runtimes():
    pytest.importorskip("onnxruntime")
    from egonav.check import check_descriptor
    from egonav.vpr import VprConfig, make_descriptor
    from egonav.vpr.vpr_sim import SHIPPED_ONNX, SHIPPED_WEIGHTS, check_vpr_sim_export

    backends = [make_descriptor(VprConfig(backend="vpr-sim", runtime=r)) for r in ("torch", "onnxruntime", "auto")]
    assert [b.runtime for b in backends] == ["torch", "onnxruntime", "onnxruntime"]
    for backend in backends[:2]:
        check_descriptor(backend)
    assert SHIPPED_WEIGHTS.stat().st_size + SHIPPED_ONNX.stat().st_size <= 10e6
    assert check_vpr_sim_export(SHIPPED_WEIGHTS, SHIPPED_ONNX) < 1e-4


def test_weights_without_an_onnx_file_beside_them_run_on_a_cached_export(tmp_path, monkeypatch):
    pytest.importorskip("onnxruntime")
    import shutil

    monkeypatch.setenv("EGONAV_CACHE_DIR", str(tmp_path / "cache"))
    from egonav.runtime import export_cache_dir
    from egonav.vpr import VprConfig, make_descriptor
    from egonav.vpr.vpr_sim import SHIPPED_WEIGHTS

    alone = tmp_path / "mine.safetensors"
    shutil.copy(SHIPPED_WEIGHTS, alone)
    images = list(np.random.default_rng(3).integers(0, 256, (2, 240, 320, 3), dtype=np.uint8))
    on_ort = make_descriptor(VprConfig(backend="vpr-sim", checkpoint=str(alone)))
    on_torch = make_descriptor(VprConfig(backend="vpr-sim", checkpoint=str(alone), runtime="torch"))
    assert (on_ort.runtime, on_torch.runtime) == ("onnxruntime", "torch")
    assert not alone.with_suffix(".onnx").exists()
    assert len(list(export_cache_dir().glob("vpr-sim-*.onnx"))) == 1
    assert np.abs(on_ort.describe(images) - on_torch.describe(images)).max() < 1e-4