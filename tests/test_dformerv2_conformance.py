"""DFormerv2 against the official model's golden outputs (../shared/conformance)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.checkpoints import CheckpointError  # noqa: E402
from egonav.perception.dformerv2 import DFormerV2, load_dformerv2  # noqa: E402
from tests.conformance import CONFORMANCE, checksum, manifest, recipe_weights  # noqa: E402

S_NYU_SHA256 = "ce36a59d7cae130ddc296e94bcb59a4d9670b2d19626dd1e8fbfbc47f8d7d262"
MANIFEST = "dformerv2_state_dict_manifest.json"


def _entries(model):
    return [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]


def _recipe_model(variant="S", dataset="NYUDepthv2"):
    """Our model with recipe-R1 weights; the constructed angle/decay buffers are kept as built."""
    model = DFormerV2(variant, dataset)
    entries = manifest(MANIFEST, f"DFormerv2_{variant}_{dataset}")
    own = model.state_dict()
    constructed = {k: own[k].numpy() for k, _, _ in entries if k.endswith((".angle", ".decay"))}
    weights = recipe_weights(entries, "R1", constructed)
    return model, entries, weights


@pytest.fixture(scope="module")
def golden():
    return np.load(CONFORMANCE / "dformerv2_s_golden.npz")


@pytest.fixture(scope="module")
def small_nyu():
    model, entries, weights = _recipe_model()
    assert checksum(entries, weights) == S_NYU_SHA256  # recipe and torch-float32 buffers as the official ones
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.mark.parametrize("variant", ["S", "B", "L"])
@pytest.mark.parametrize("dataset", ["NYUDepthv2", "SUNRGBD"])
def test_manifests_match_our_modules(variant, dataset):
    model = DFormerV2(variant, dataset)
    assert _entries(model) == manifest(MANIFEST, f"DFormerv2_{variant}_{dataset}")  # names, shapes, dtypes, order


def test_encoder_head_and_argmax_match_the_official_model(small_nyu, golden):
    small_nyu.set_nmf_bases(torch.from_numpy(golden["nmf_bases"]))
    rgb, depth = torch.from_numpy(golden["rgb_in"]), torch.from_numpy(golden["depth_in"])
    with torch.no_grad():
        features = small_nyu.backbone(rgb, depth)
        for i, feature in enumerate(features):
            np.testing.assert_allclose(feature.numpy(), golden[f"enc{i}"], atol=1e-4, err_msg=f"enc{i}")
        low = small_nyu.decode_head(features)
        np.testing.assert_allclose(low.numpy(), golden["logits_lowres"], atol=1e-4)
        full = small_nyu(rgb, depth).argmax(1).numpy()
    assert (full == golden["argmax_full"]).mean() >= 0.999


def test_fixed_bases_are_deterministic_and_random_bases_are_not(small_nyu, golden):
    rgb, depth = torch.from_numpy(golden["rgb_in"]), torch.from_numpy(golden["depth_in"])
    small_nyu.set_nmf_bases(torch.from_numpy(golden["nmf_bases"]))
    with torch.no_grad():
        a, b = small_nyu.lowres_logits(rgb, depth), small_nyu.lowres_logits(rgb, depth)
        assert torch.equal(a, b)
        small_nyu.set_nmf_bases(None)  # the official behaviour: fresh torch.rand bases per call
        c, d = small_nyu.lowres_logits(rgb, depth), small_nyu.lowres_logits(rgb, depth)
    small_nyu.set_nmf_bases(torch.from_numpy(golden["nmf_bases"]))
    assert not torch.equal(c, d)
    with pytest.raises(ValueError, match="NMF bases must have shape"):
        small_nyu.set_nmf_bases(torch.zeros(1, 512, 32))


def test_official_checkpoint_layout_loads_and_is_identified(small_nyu, tmp_path):
    path = tmp_path / "DFormerv2_Small_NYU.pth"
    torch.save({"model": small_nyu.state_dict(), "optimizer": {}, "epoch": 1, "iteration": 10}, path)
    model = load_dformerv2(path)
    assert (model.variant, model.dataset, model.num_classes) == ("S", "NYUDepthv2", 40)
    with pytest.raises(CheckpointError, match="size is S, expected B"):
        load_dformerv2(path, variant="B")
    with pytest.raises(CheckpointError, match="label set is NYUDepthv2, expected SUNRGBD"):
        load_dformerv2(path, dataset="SUNRGBD")


def test_a_checkpoint_with_another_class_count_is_refused(small_nyu, tmp_path):
    state = dict(small_nyu.state_dict())
    state["decode_head.conv_seg.weight"] = torch.zeros(21, 512, 1, 1)
    path = tmp_path / "odd.pth"
    torch.save(state, path)
    with pytest.raises(CheckpointError, match="21 classes"):
        load_dformerv2(path)


def test_a_truncated_state_dict_names_the_missing_keys(small_nyu, tmp_path):
    state = {k: v for k, v in small_nyu.state_dict().items() if "extra_norms.2" not in k}
    path = tmp_path / "partial.pth"
    torch.save(state, path)
    with pytest.raises(CheckpointError, match="missing keys.*extra_norms.2"):
        load_dformerv2(path)
