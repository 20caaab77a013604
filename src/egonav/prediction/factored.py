"""ViNT and NoMaD split at their observation encoder, with each frame's token computed once.

Both networks encode every context frame on its own (an EfficientNet-B0 and a linear compression per frame)
before anything mixes the frames, so a frame's token does not depend on the other frames or on the goal. In
consecutive control cycles the context is the same frames shifted by one; :class:`FrameTokenCache` keeps the
tokens of the last context and encodes only the frames it has not seen. A batch of temporal distances to
several map views (the navigate loop's candidates) then encodes the context once, not once per view. The
outputs are those of the whole network (the same operations on the same inputs; within float tolerance on
onnxruntime, test).

The parts, in torch or as ONNX files (the cached export of ``prediction.runtime``): ``frames`` (N, 3, H, W) →
(N, D) tokens; ViNT's ``head`` (obs_tokens (B, C + 1, D), current (B, 3, H, W), goal (B, 3, H, W)) → (distance
(B, 1), actions (B, len, 4)); NoMaD's ``condition`` (obs_tokens, current, goal, goal_mask (B,) int64) → (B, D),
besides its noise network and distance head (:mod:`egonav.prediction.onnx_nomad`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn

__all__ = ["FactoredVintRunner", "FrameTokenCache", "NoMaDCondition", "ViNTHead", "factored_nomad_parts",
           "factored_vint_runner"]


class _Frames(nn.Module):
    """The per-frame part: a model's ``frame_tokens``."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.model.frame_tokens(frames)


class ViNTHead(nn.Module):
    """ViNT after its observation encoder: the goal token, the transformer and the heads."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, obs_tokens: torch.Tensor, current: torch.Tensor, goal: torch.Tensor):
        goal_token = self.model.goal_token(current, goal).unsqueeze(1)
        return self.model.outputs(torch.cat([obs_tokens, goal_token], dim=1))


class NoMaDCondition(nn.Module):
    """NoMaD's vision encoder after the observation encoder: the goal token and the masked transformer mean."""

    def __init__(self, encoder: nn.Module) -> None:
        super().__init__()
        self.encoder = encoder

    def forward(self, obs_tokens: torch.Tensor, current: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor):
        goal_token = self.encoder.goal_token(current, goal).unsqueeze(1)
        return self.encoder.condition(torch.cat([obs_tokens, goal_token], dim=1), goal_mask)


class FrameTokenCache:
    """Tokens of the frames of one context (1, 3·(C + 1), H, W), each frame encoded once while it stays in the
    context (frames are recognised by their content)."""

    def __init__(self, encode: Callable[[np.ndarray], np.ndarray]) -> None:
        self.encode = encode
        self._tokens: dict[bytes, np.ndarray] = {}

    def reset(self) -> None:
        self._tokens = {}

    def tokens(self, obs: np.ndarray) -> np.ndarray:
        """(C + 1, D) tokens of the context ``obs``, oldest first."""
        chunks = np.ascontiguousarray(obs[0].reshape(-1, 3, *obs.shape[2:]))
        keys = [chunk.tobytes() for chunk in chunks]
        new = [k for k, key in enumerate(keys) if key not in self._tokens and key not in keys[:k]]
        known = {key: self._tokens[key] for key in keys if key in self._tokens}
        if new:
            for k, token in zip(new, self.encode(chunks[new])):
                known[keys[k]] = token
        self._tokens = known
        return np.stack([known[key] for key in keys])


class FactoredVintRunner:
    """A ViNT runner (the predictor's ``run``) on the split network: ``__call__(obs, goal)`` and
    ``distances(obs, goals)`` encode each context frame once."""

    def __init__(self, frames: Callable[[np.ndarray], np.ndarray],
                 head: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]) -> None:
        self.cache, self.head = FrameTokenCache(frames), head

    def reset(self) -> None:
        self.cache.reset()

    def __call__(self, obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.head(self.cache.tokens(obs)[None], np.ascontiguousarray(obs[:, -3:]), goal)

    def distances(self, obs: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """(B,) temporal distances from one context to B goals."""
        batch = len(goals)
        tokens = np.repeat(self.cache.tokens(obs)[None], batch, axis=0)
        return np.asarray(self.head(tokens, np.repeat(obs[:, -3:], batch, axis=0), goals)[0]).ravel()


def _example_frames(model_size: tuple[int, int]) -> torch.Tensor:
    width, height = model_size
    return torch.zeros(1, 3, height, width)


def _export(module: nn.Module, inputs: tuple, path: Path, names: list[str], outputs: list[str]) -> Path:
    from egonav.onnx_io import export_onnx

    return export_onnx(module, inputs, path, names, outputs, dynamic_axes={n: {0: "batch"} for n in names + outputs})


def _onnx_function(path: Path, names: tuple[str, ...], outputs: list[str]):
    from egonav.onnx_io import ort_session

    session = ort_session(path)
    if len(outputs) > 1:
        return lambda *arrays: tuple(session.run(outputs, dict(zip(names, arrays))))
    return lambda *arrays: session.run(outputs, dict(zip(names, arrays)))[0]


def factored_vint_runner(model: nn.Module, runtime: str, weights: str | Path | None = None,
                         kind: str = "vint") -> FactoredVintRunner:
    """The split ViNT on ``runtime`` ('torch', or 'onnxruntime': two files exported once into the cache,
    keyed by the hash of ``weights`` and ``kind``)."""
    from egonav.prediction.vint import VINT_IMAGE_SIZE

    frames_module, head = _Frames(model.eval()), ViNTHead(model)
    if runtime == "torch":
        from egonav.runtime import apply_torch_threads, torch_function

        apply_torch_threads()
        return FactoredVintRunner(torch_function(frames_module), torch_function(head, outputs=2))
    from egonav.runtime import cached_export

    frame = _example_frames(VINT_IMAGE_SIZE)
    tokens = torch.zeros(1, model.context_size + 1, model.obs_encoding_size)
    frames_file = cached_export(weights, f"{kind}-frames", lambda p: _export(frames_module, (frame,), p, ["frames"],
                                                                             ["tokens"]))
    head_file = cached_export(weights, f"{kind}-head", lambda p: _export(head, (tokens, frame, frame), p,
                                                                         ["obs_tokens", "current", "goal"],
                                                                         ["distance", "actions"]))
    return FactoredVintRunner(_onnx_function(frames_file, ("frames",), ["tokens"]),
                              _onnx_function(head_file, ("obs_tokens", "current", "goal"), ["distance", "actions"]))


def factored_nomad_parts(model: nn.Module, runtime: str, weights: str | Path | None = None, kind: str = "nomad"):
    """NoMaD's parts (:class:`egonav.prediction.nomad.NoMaDParts`) with the split vision encoder and a frame
    token cache, on ``runtime`` ('torch' or 'onnxruntime': four files exported once into the cache)."""
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, TRAJECTORY_LENGTH, NoMaDParts

    encoder = model.vision_encoder.eval()
    frames_module, condition = _Frames(encoder), NoMaDCondition(encoder)
    if runtime == "torch":
        from egonav.runtime import apply_torch_threads, torch_function

        apply_torch_threads()
        frames, conditioned = torch_function(frames_module), torch_function(condition)
        noise, distance = torch_function(model.noise_pred_net), torch_function(model.dist_pred_net)
    else:
        from egonav.runtime import cached_export

        frame = _example_frames(NOMAD_IMAGE_SIZE)
        dim = encoder.obs_encoding_size
        tokens, mask = torch.zeros(1, encoder.context_size + 1, dim), torch.zeros(1, dtype=torch.long)
        cond = torch.zeros(1, dim)
        specs = {"frames": (frames_module, (frame,), ["frames"], ["tokens"]),
                 "condition": (condition, (tokens, frame, frame, mask), ["obs_tokens", "current", "goal", "goal_mask"],
                               ["cond"]),
                 "noise_pred": (model.noise_pred_net, (torch.zeros(1, TRAJECTORY_LENGTH, 2), mask, cond),
                                ["sample", "timestep", "cond"], ["noise"]),
                 "dist_pred": (model.dist_pred_net, (cond,), ["cond"], ["distance"])}
        functions = {}
        for part, (module, inputs, names, outputs) in specs.items():
            path = cached_export(weights, f"{kind}-{part}", lambda p, m=module, i=inputs, n=names, o=outputs:
                                 _export(m, i, p, n, o))
            functions[part] = _onnx_function(path, tuple(names), outputs)
        frames, conditioned = functions["frames"], functions["condition"]
        noise, distance = functions["noise_pred"], functions["dist_pred"]
    cache = FrameTokenCache(frames)

    def encode(obs: np.ndarray, goal: np.ndarray, goal_mask: np.ndarray) -> np.ndarray:
        batch = len(goal)
        tokens = np.repeat(cache.tokens(obs[:1])[None], batch, axis=0)
        return conditioned(tokens, np.repeat(obs[:1, -3:], batch, axis=0), goal, goal_mask)

    return NoMaDParts(encode, noise, distance, encoder.context_size, reset=cache.reset)
