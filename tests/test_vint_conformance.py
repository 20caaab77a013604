"""ViNT against the official model's golden outputs (../shared/conformance, section 6)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.prediction.gnm import normalise_frames  # noqa: E402
from egonav.prediction.vint import ViNT  # noqa: E402
from tests.conformance import checksum, fixture, manifest, recipe_weights  # noqa: E402


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("vint_golden.npz"))


def build(golden, variant):
    """Our ViNT with the recipe weights of ``variant`` (state_dict layout and checksum checked first)."""
    late = variant == "vint_late_fusion"
    entries = manifest("vint_state_dict_manifest.json", variant)
    model = ViNT(context_size=0 if late else 5, late_fusion=late)
    ours = [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert ours == entries
    stored = golden["lf_pos_enc" if late else "pos_enc"]
    # our constructor's float32 sin/cos agree with the official build's to a few ulp (≤ 1.8e-7 here: torch versions
    # differ there); the checkpoint's buffer is what a model runs with, so the stored one is loaded
    np.testing.assert_allclose(model.decoder.positional_encoding.pos_enc.numpy(), stored, rtol=0, atol=5e-7)
    weights = recipe_weights(entries, "R2", {"decoder.positional_encoding.pos_enc": stored})
    assert checksum(entries, weights) == str(golden["lf_weights_sha256" if late else "weights_sha256"])
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.fixture(scope="module")
def model(golden):
    return build(golden, "vint")


def close(ours, ref, atol=1e-4, rtol=1e-4):
    np.testing.assert_allclose(np.asarray(ours, dtype=np.float64), np.asarray(ref, dtype=np.float64), atol=atol, rtol=rtol)


def test_frames_become_the_model_inputs_bit_exactly(golden):
    np.testing.assert_array_equal(normalise_frames(list(golden["obs_frames_uint8"])), golden["obs"])
    np.testing.assert_array_equal(normalise_frames([golden["goal_frame_uint8"]]), golden["goal"])


def test_features_tokens_and_transformer_match(model, golden):
    obs, goal = torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"])
    with torch.no_grad():
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)
        close(model.obs_encoder.pooled(frames)[None], golden["obs_feat"])
        close(model.goal_encoder.pooled(torch.cat([obs[:, 15:], goal], 1)), golden["goal_feat"])
        tokens = model.tokens(obs, goal)
        close(tokens, golden["tokens"])
        close(model.decoder.sa_decoder(model.decoder.positional_encoding(tokens)), golden["transformer_out"], atol=2e-4)
        close(model.decoder(tokens), golden["final_repr"], atol=2e-4)
        close(model.action_predictor(model.decoder(tokens)), golden["action_raw"])


def test_distance_and_actions_match(model, golden):
    with torch.no_grad():
        dist, action = model(torch.from_numpy(golden["obs"]), torch.from_numpy(golden["goal"]))
    close(dist, golden["dist"])
    close(action, golden["action"])
    close(dist, golden["dist_fp64"], atol=1e-4)


def test_a_batch_keeps_each_contexts_frames_together(model, golden):
    with torch.no_grad():
        obs, goal = torch.from_numpy(golden["batch_obs"]), torch.from_numpy(golden["batch_goal"])
        close(model.tokens(obs, goal), golden["batch_tokens"])
        dist, action = model(obs, goal)
    close(dist, golden["batch_dist"])
    close(action, golden["batch_action"])


def test_late_fusion_matches(golden):
    late = build(golden, "vint_late_fusion")
    with torch.no_grad():
        dist, action = late(torch.from_numpy(golden["lf_obs"]), torch.from_numpy(golden["lf_goal"]))
    close(dist, golden["lf_dist"])
    close(action, golden["lf_action"])
