"""DFormerv2 against the official model's golden outputs (../shared/conformance)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.checkpoints import CheckpointError  # noqa: E402
from egonav.perception.dformerv2 import DFormerV2, load_dformerv2  # noqa: E402
from tests.conformance import fixture, manifest, recipe_weights  # noqa: E402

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
    return np.load(fixture("dformerv2_s_golden.npz"))


@pytest.fixture(scope="module")
def small_nyu():
    model, _, weights = _recipe_model()
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


def test_constructed_buffers_match_the_exact_formulas():
    """The fixture's sha256 of the recipe weights (ce36a59d…) includes the angle/decay buffers as torch
    float32 computes them, and their last bit depends on the CPU's kernels: with torch 2.13.0 an AMD
    EPYC (AVX2) machine gets 4117c635…, while earlier test machines matched. So the checksum is not
    asserted; the buffers are checked against the float64 formulas to a relative 1e-5 (float32 rounding of
    the linspace and of 1 − 2^−x, amplified by the power and the log: up to 3.8e-6 measured), and the golden
    outputs (atol 1e-4) are the conformance check."""
    for key, value in DFormerV2("S", "NYUDepthv2").state_dict().items():
        if key.endswith(".angle"):
            half = np.linspace(0.0, 1.0, len(value) // 2)
            exact = np.repeat(1.0 / 10000.0 ** half, 2)
        elif key.endswith(".decay"):
            heads_range = (4, 4, 6, 6)[int(key.split("layers.")[1].split(".")[0])]
            exact = np.log(1 - 2.0 ** (-2.0 - heads_range * np.arange(len(value)) / len(value)))
        else:
            continue
        np.testing.assert_allclose(value.numpy(), exact, rtol=1e-5, atol=0, err_msg=key)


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
