"""NoMaD's vision encoder against the official model's golden outputs (../shared/conformance, section 6.4)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.prediction.nomad import NoMaDVisionEncoder  # noqa: E402
from tests.conformance import fixture, manifest, recipe_weights  # noqa: E402

PREFIX = "vision_encoder."


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("nomad_golden.npz"))


@pytest.fixture(scope="module")
def encoder(golden):
    """Our encoder with the recipe weights of the manifest's vision_encoder entries (each checked by its sum)."""
    entries = manifest("nomad_state_dict_manifest.json", "nomad")
    sums = dict(zip((k for k, _, _ in entries), golden["weights_sum_per_key"]))
    ours = [e for e in entries if e[0].startswith(PREFIX)]
    model = NoMaDVisionEncoder()
    layout = [(PREFIX + k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert layout == ours
    stored = golden["pos_enc"]
    np.testing.assert_allclose(model.positional_encoding.pos_enc.numpy(), stored, rtol=0, atol=5e-7)
    weights = recipe_weights(ours, "R2", {PREFIX + "positional_encoding.pos_enc": stored})
    for key, value in weights.items():
        assert float(value.astype(np.float64).sum()) == pytest.approx(sums[key], rel=1e-9, abs=1e-9), key
    model.load_state_dict({k.removeprefix(PREFIX): torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


def close(ours, ref, atol):
    np.testing.assert_allclose(np.asarray(ours, dtype=np.float64), np.asarray(ref, dtype=np.float64), atol=atol, rtol=1e-4)


def test_features_and_tokens_match(encoder, golden):
    obs, goal = torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"])
    with torch.no_grad():
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)
        close(encoder.obs_encoder.pooled(frames).reshape(4, 2, -1).transpose(0, 1), golden["obs_feat"], 1e-4)
        close(encoder.goal_encoder.pooled(torch.cat([obs[:, 9:], goal], 1)), golden["goal_feat"], 1e-4)
        close(encoder.tokens(obs, goal), golden["tokens"], 1e-4)


@pytest.mark.parametrize("mask, key", [([0, 0], "enc_mask0"), ([1, 1], "enc_mask1"), ([0, 1], "enc_mask01")])
def test_the_conditioning_with_the_goal_used_or_masked(encoder, golden, mask, key):
    with torch.no_grad():
        out = encoder(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]), torch.tensor(mask))
    close(out, golden[key], 2e-4)


def test_a_masked_goal_has_no_effect(encoder, golden):
    obs, mask = torch.from_numpy(golden["obs"]), torch.tensor([1, 1])
    with torch.no_grad():
        a = encoder(obs, torch.from_numpy(golden["goal"]), mask)
        b = encoder(obs, torch.from_numpy(golden["goal_alt"]), mask)
    assert torch.equal(a, b)
