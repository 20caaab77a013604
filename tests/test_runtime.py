"""One runtime choice for the learned backends: onnxruntime on exports cached by the weights' hash, or torch."""

import numpy as np
import pytest

from egonav.runtime import cached_export, choose_runtime, export_cache_dir, set_threads

pytest.importorskip("onnxruntime")
torch = pytest.importorskip("torch")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EGONAV_CACHE_DIR", str(tmp_path / "cache"))
    return export_cache_dir()


def test_auto_picks_onnxruntime_where_it_is_installed():
    assert choose_runtime("auto", "gnm") == "onnxruntime"
    assert choose_runtime("torch", "gnm") == "torch"
    with pytest.raises(ValueError, match="unknown runtime 'tensorrt'"):
        choose_runtime("tensorrt", "gnm")


def test_an_export_is_made_once_per_weights_content(cache, tmp_path):
    calls = []

    def export(path):
        calls.append(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"onnx")

    a, same, other = tmp_path / "a.bin", tmp_path / "copy.bin", tmp_path / "b.bin"
    a.write_bytes(b"weights")
    same.write_bytes(b"weights")
    other.write_bytes(b"other weights")
    first = cached_export(a, "gnm", export)
    assert cached_export(same, "gnm", export) == first and len(calls) == 1  # same bytes: the same export
    assert cached_export(other, "gnm", export) != first and len(calls) == 2
    assert cached_export(a, "gnm-context3", export) != first  # another kind of model: its own export
    assert first.parent == cache
    with pytest.raises(ValueError, match="does not exist"):
        cached_export(tmp_path / "missing.pth", "gnm", export)


def _frames(seed):
    return list(np.random.default_rng(seed).integers(0, 256, (7, 240, 320, 3), dtype=np.uint8))


def _predict(predictor, frames):
    from egonav.geometry import Pose2D
    from egonav.prediction.base import SubgoalQuery

    for i, frame in enumerate(frames[:-1]):
        predictor.push(frame, 0.25 * i)
    return predictor.predict(SubgoalQuery(frames[-1], Pose2D(0, 0, 0), Pose2D(1, 0, 0)))


def test_gnm_sim_gives_the_same_waypoints_on_both_runtimes(cache):
    from egonav.prediction import PredictionConfig, make_predictor

    frames = _frames(0)
    on_torch = _predict(make_predictor(PredictionConfig(predictor="gnm-sim", runtime="torch"), None), frames)
    on_ort = _predict(make_predictor(PredictionConfig(predictor="gnm-sim"), None), frames)
    np.testing.assert_allclose(on_ort.waypoints, on_torch.waypoints, atol=1e-4)
    assert on_ort.distance == pytest.approx(on_torch.distance, abs=1e-3)
    assert [p.name.split("-")[:2] for p in cache.glob("*.onnx")] == [["gnm", "sim"]]


def test_an_official_gnm_layout_checkpoint_runs_on_both_runtimes(cache, tmp_path):
    from egonav.prediction import PredictionConfig, make_predictor
    from egonav.prediction.gnm import GNM

    torch.manual_seed(1)
    path = tmp_path / "gnm.pth"
    torch.save(GNM().state_dict(), path)
    frames = _frames(1)
    results = [_predict(make_predictor(PredictionConfig(predictor="gnm", checkpoint=str(path), runtime=r), None), frames)
               for r in ("torch", "onnxruntime")]
    np.testing.assert_allclose(results[1].waypoints, results[0].waypoints, atol=1e-4)


def test_mixvpr_descriptors_agree_on_both_runtimes(cache, tmp_path):
    from egonav.vpr import VprConfig, make_descriptor
    from egonav.vpr.mixvpr import MixVPR

    torch.manual_seed(2)
    path = tmp_path / "mixvpr.pth"
    torch.save(MixVPR(out_channels=64, out_rows=2).state_dict(), path)
    images = _frames(2)[:2]
    backends = [make_descriptor(VprConfig(backend="mixvpr", checkpoint=str(path), runtime=r)) for r in ("torch", "auto")]
    assert [b.runtime for b in backends] == ["torch", "onnxruntime"] and backends[1].dim == 128
    assert np.abs(backends[0].describe(images) - backends[1].describe(images)).max() < 1e-4


def test_the_thread_setting_reaches_torch(monkeypatch):
    import egonav.runtime

    monkeypatch.setattr(egonav.runtime, "_threads", None)  # the process's setting is restored after the test
    before = torch.get_num_threads()
    try:
        set_threads(1)
        assert torch.get_num_threads() == 1
        with pytest.raises(ValueError, match="≥ 1"):
            set_threads(0)
    finally:
        torch.set_num_threads(before)
