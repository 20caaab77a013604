"""MixVPR against the official model's golden outputs (../shared/conformance)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.checkpoints import CheckpointError  # noqa: E402
from egonav.vpr import VprConfig, make_descriptor  # noqa: E402
from egonav.vpr.mixvpr import MixVPR, MixVprBackend, preprocess  # noqa: E402
from tests.conformance import checksum, fixture, manifest, recipe_weights  # noqa: E402

VARIANTS = {4096: (1024, 4, "16dd73f52359432f3fe61c7988fc41799da1f155892da176c2527ffb15a05d22"),
            512: (256, 2, "d23ee0a3d4016cb20616374bd7b0f57564fea4f61146d78ac51aa0e0e5afd706"),
            128: (64, 2, "b0986708505bf68a76b6ab287c52e433f7b85016dcc54a2946b2c49068a093ff")}


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("mixvpr_golden.npz"))


def _model(dim):
    channels, rows, digest = VARIANTS[dim]
    entries = manifest("mixvpr_state_dict_manifest.json", f"resnet50_MixVPR_{dim}")
    model = MixVPR(out_channels=channels, out_rows=rows)
    ours = [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert ours == entries  # names, shapes, dtypes and order
    weights = recipe_weights(entries, "R1")
    assert checksum(entries, weights) == digest
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.mark.parametrize("dim", [4096, 512, 128])
def test_descriptors_match_the_official_model(dim, golden):
    model = _model(dim)
    with torch.no_grad():
        x = torch.from_numpy(golden["input"])
        desc = model(x).numpy()
        if dim == 4096:
            feat = model.backbone(x).flatten(2)
            np.testing.assert_allclose(feat.mean(-1).numpy(), golden["backbone_feat_mean_c"], atol=1e-4, rtol=1e-4)
            np.testing.assert_allclose(feat.std(-1).numpy(), golden["backbone_feat_std_c"], atol=1e-4, rtol=1e-4)
    np.testing.assert_allclose(desc, golden[f"desc_{dim}"], atol=1e-5)


def test_checkpoint_file_loads_strictly_and_describes(tmp_path):
    model = _model(512)
    path = tmp_path / "mixvpr512.ckpt"
    torch.save({"state_dict": {f"module.{k}": v for k, v in model.state_dict().items()}}, path)
    backend = make_descriptor(VprConfig(backend="mixvpr", checkpoint=str(path)))
    assert backend.dim == 512 and backend.name == "mixvpr-512"
    rng = np.random.default_rng(0)
    desc = backend.describe([rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)])
    assert desc.shape == (1, 512) and np.linalg.norm(desc) == pytest.approx(1.0, abs=1e-5)


def test_preprocessing_is_bicubic_320_imagenet():
    img = np.full((48, 64, 3), 255, np.uint8)
    x = preprocess([img])
    assert x.shape == (1, 3, 320, 320)
    np.testing.assert_allclose(x[0, :, 0, 0].numpy(), (1 - np.array([0.485, 0.456, 0.406])) / np.array([0.229, 0.224, 0.225]),
                               rtol=1e-5)


def test_mismatched_and_broken_checkpoints_name_the_problem(tmp_path):
    state = _model(128).state_dict()
    del state["aggregator.row_proj.bias"]
    state["extra.weight"] = torch.zeros(1)
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="missing keys .*aggregator.row_proj.bias.*unexpected keys .*extra.weight"):
        MixVprBackend.from_checkpoint(tmp_path / "bad.pt")
    (tmp_path / "trunc.pt").write_bytes((tmp_path / "bad.pt").read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="trunc.pt"):
        MixVprBackend.from_checkpoint(tmp_path / "trunc.pt")
