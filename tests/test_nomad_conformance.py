"""NoMaD against the official model's golden outputs (../shared/conformance, section 6.4): the vision encoder,
the noise network, the distance head, the DDPM schedule and both sampling runs step by step."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from egonav.prediction.nomad import (  # noqa: E402
    NoMaD,
    NoMaDVisionEncoder,
    actions_from_deltas,
    ddpm_schedule,
    ddpm_step,
    sample_actions,
    torch_parts,
)
from tests.conformance import checksum, fixture, manifest, recipe_weights  # noqa: E402

PREFIX = "vision_encoder."


@pytest.fixture(scope="module")
def golden():
    return np.load(fixture("nomad_golden.npz"))


@pytest.fixture(scope="module")
def encoder(nomad):
    return nomad.vision_encoder


def test_our_positional_encoding_is_the_constructed_one(golden):
    # float32 sin/cos of another torch version differ by a few ulp; a checkpoint's own buffer is what runs
    np.testing.assert_allclose(NoMaDVisionEncoder().positional_encoding.pos_enc.numpy(), golden["pos_enc"], atol=5e-7,
                               rtol=0)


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


@pytest.fixture(scope="module")
def nomad(golden):
    """The whole model with the recipe weights (layout and checksum checked)."""
    entries = manifest("nomad_state_dict_manifest.json", "nomad")
    model = NoMaD()
    layout = [(k, tuple(v.shape), str(v.dtype).removeprefix("torch.")) for k, v in model.state_dict().items()]
    assert layout == entries
    weights = recipe_weights(entries, "R2", {PREFIX + "positional_encoding.pos_enc": golden["pos_enc"]})
    assert checksum(entries, weights) == str(golden["weights_sha256"])
    model.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=True)
    return model.eval()


@pytest.mark.parametrize("t", [0, 4, 9])
def test_the_noise_network_at_a_step(nomad, golden, t):
    with torch.no_grad():
        noise = nomad.noise_pred_net(torch.from_numpy(golden["sample"]), torch.tensor(t), torch.from_numpy(golden["enc_mask0"]))
        per_sample = nomad.noise_pred_net(torch.from_numpy(golden["sample"]), torch.full((2,), t),
                                          torch.from_numpy(golden["enc_mask0"]))
    close(noise, golden[f"noise_pred_t{t}"], 1e-4)
    assert torch.equal(noise, per_sample)


def test_the_noise_network_with_a_step_per_sample_and_the_distance_head(nomad, golden):
    with torch.no_grad():
        noise = nomad.noise_pred_net(torch.from_numpy(golden["sample"]), torch.from_numpy(golden["timestep_mix"]),
                                     torch.from_numpy(golden["enc_mask0"]))
        dist = nomad.dist_pred_net(torch.from_numpy(golden["enc_mask0"]))
    close(noise, golden["noise_pred_tmix"], 1e-4)
    close(dist, golden["dist"], 1e-4)


def test_the_schedule_is_the_squared_cosine_one(golden):
    schedule = ddpm_schedule()
    np.testing.assert_array_equal(schedule.timesteps, golden["sched_timesteps"])
    np.testing.assert_allclose(schedule.betas, golden["sched_betas"], rtol=1e-6)
    np.testing.assert_allclose(schedule.alphas_cumprod, golden["sched_alphas_cumprod"], rtol=1e-6)


@pytest.mark.parametrize("run, key", [("nav", "enc_mask0"), ("explore", "enc_mask1")])
def test_sampling_step_by_step_and_the_waypoints(nomad, golden, run, key):
    schedule = ddpm_schedule()
    cond = np.repeat(golden[key][:1], 8, axis=0)
    parts = torch_parts(nomad)
    x, variance = golden["init_noise"], golden["variance_noise"]
    for i, t in enumerate(schedule.timesteps):
        noise = parts.predict_noise(x, np.full(8, int(t)), cond)
        close(noise, golden[f"{run}_noise_pred"][i], 3e-4)
        x, x0 = ddpm_step(noise, int(t), x, schedule, variance[i] if t > 0 else None)
        close(x0, golden[f"{run}_x0_pred"][i], 3e-4)
        close(x, golden[f"{run}_trajectory"][i], 3e-4)
    sampled = sample_actions(lambda x, t: parts.predict_noise(x, np.full(8, t), cond), golden["init_noise"], schedule,
                             variance)
    close(sampled, golden[f"{run}_naction"], 3e-4)
    close(actions_from_deltas(sampled), golden[f"{run}_action"], 1e-3)


def test_get_action_by_hand():
    # deltas −1 → the minimum (−2.5, −4) and +1 → the maximum (5, 4), summed over the horizon
    waypoints = actions_from_deltas(np.array([[[-1.0, -1.0], [1.0, 1.0]]]))
    np.testing.assert_allclose(waypoints, [[[-2.5, -4.0], [2.5, 0.0]]])


def test_the_released_state_dict_loads_strictly_and_bad_files_are_named(nomad, tmp_path):
    from egonav.checkpoints import CheckpointError
    from egonav.prediction.nomad import load_nomad

    torch.save({f"module.{k}": v for k, v in nomad.state_dict().items()}, tmp_path / "nomad.pth")  # DataParallel
    loaded = load_nomad(tmp_path / "nomad.pth")
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), nomad.state_dict().values()))
    state = dict(nomad.state_dict())
    state.pop("noise_pred_net.final_conv.1.bias")
    torch.save(state, tmp_path / "missing.pth")
    with pytest.raises(CheckpointError, match="missing keys .*final_conv.1.bias"):
        load_nomad(tmp_path / "missing.pth")


def test_the_nomad_predictor_samples_repeatably_after_a_reset(nomad, tmp_path):
    from egonav.geometry import Pose2D
    from egonav.prediction import PredictionConfig, make_predictor
    from egonav.prediction.base import SubgoalQuery
    from egonav.sim.robot import RobotConfig

    torch.save(nomad.state_dict(), tmp_path / "nomad.pth")
    predictor = make_predictor(PredictionConfig(predictor="nomad", checkpoint=str(tmp_path / "nomad.pth"),
                                                context_size=3, runtime="auto"), RobotConfig().camera())
    rng = np.random.default_rng(4)
    frames = [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8) for _ in range(5)]
    goal = SubgoalQuery(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), Pose2D.identity(), Pose2D.identity())
    runs = []
    for _ in range(2):
        predictor.reset()
        for i, frame in enumerate(frames):
            predictor.push(frame, 0.25 * i)
        runs.append(predictor.predict(goal))
    assert runs[0].waypoints.shape == (8, 3)
    np.testing.assert_array_equal(runs[0].waypoints, runs[1].waypoints)
    np.testing.assert_array_equal(runs[0].waypoint, runs[0].waypoints[2])
    on_torch = make_predictor(PredictionConfig(predictor="nomad", checkpoint=str(tmp_path / "nomad.pth"),
                                               context_size=3, runtime="torch"), RobotConfig().camera())
    for i, frame in enumerate(frames):
        on_torch.push(frame, 0.25 * i)
    np.testing.assert_allclose(on_torch.predict(goal).waypoints, runs[0].waypoints, atol=1e-3)  # auto: onnxruntime
