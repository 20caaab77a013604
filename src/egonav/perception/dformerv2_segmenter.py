"""DFormerv2 as a segmenter: the official input encoding, class logits → traversable mask + confidence.

The network runs either in torch (an official ``.pth`` checkpoint, :mod:`egonav.perception.dformerv2`)
or in onnxruntime (a model written by ``egonav export dformerv2``); this module itself needs neither.

Encoding (reference sheet, section 2.2): the RGB channel order depends on the label set the checkpoint
was trained on (NYUDepthv2 checkpoints read BGR, SUNRGBD ones RGB), then /255 and ImageNet mean/std;
depth goes through the official dataset pipeline (hole filling, per-frame min-max, the Greys_r curve,
8 bits) and (x − 0.48)/0.28. Frames are resized (bilinear RGB, nearest depth) to the network's input
size; the class logits come back at 1/8 of it and are upsampled to the frame. Traversable classes
default to floor (1) and floor mat (19), 0-based channels of both label sets; confidence is their summed
softmax probability, the mask is confidence ≥ 0.5.

Per-frame min-max makes the depth encoding scene-dependent (a far wall changes how the floor is
encoded); this is how the checkpoints were trained, so it is kept.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from egonav.perception.base import Segmentation, check_rgbd, imagenet_normalise, resize_rgbd, segmentation_from_logits
from egonav.perception.dformerv2_labels import DATASETS, TRAVERSABLE_CLASSES

if TYPE_CHECKING:
    from egonav.perception import PerceptionConfig

__all__ = ["DFormerV2Segmenter", "check_dformerv2_export", "dformerv2_segmenter", "encode_depth", "encode_rgb", "onnx_logits_runner"]



# matplotlib "Greys_r" at 0, 1/8, …, 1 (measured; the official datasets store depth through it)
_GREYS_R_X = np.linspace(0.0, 1.0, 9)
_GREYS_R_Y = np.array([0.0, 0.145, 0.322, 0.451, 0.588, 0.741, 0.851, 0.941, 1.0])

LogitsRunner = Callable[[np.ndarray, np.ndarray], np.ndarray]


def encode_rgb(rgb: np.ndarray, bgr: bool) -> np.ndarray:
    """H×W×3 uint8 RGB → (1, 3, H, W) float32: channel order of the checkpoint, /255, ImageNet mean/std
    applied position-wise (as the official loader does on its BGR arrays)."""
    return imagenet_normalise(rgb[..., ::-1] if bgr else rgb)


def encode_depth(depth: np.ndarray) -> np.ndarray:
    """H×W metres (0, NaN, inf invalid) → (1, 3, H, W) float32 as in the official training data: holes
    filled from the nearest valid pixel, per-frame min-max normalisation, the Greys_r curve, 8-bit
    quantisation, /255, (x − 0.48)/0.28, on three identical channels. A frame without valid depth
    encodes as black."""
    from scipy.ndimage import distance_transform_edt

    d = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    grey = np.zeros(d.shape)
    if valid.any():
        if not valid.all():
            _, (rows, cols) = distance_transform_edt(~valid, return_indices=True)
            d = d[rows, cols]
        lo, hi = d.min(), d.max()
        if hi > lo:
            grey = np.interp((d - lo) / (hi - lo), _GREYS_R_X, _GREYS_R_Y)
    quantised = np.round(grey * 255.0) / 255.0
    x = ((quantised - 0.48) / 0.28).astype(np.float32)
    return np.repeat(x[None, None], 3, axis=1)


class DFormerV2Segmenter:
    """Segmenter protocol around a DFormerv2 logits runner ``(rgb, depth) → (1, C, h/8, w/8)``."""

    name = "dformerv2"

    def __init__(self, run: LogitsRunner, dataset: str, input_size_hw: tuple[int, int],
                 traversable_classes: Sequence[int] = TRAVERSABLE_CLASSES, threshold: float = 0.5) -> None:
        if dataset not in DATASETS:
            raise ValueError(f"unknown DFormerv2 label set {dataset!r}; known: {sorted(DATASETS)}")
        classes = np.asarray(list(traversable_classes), dtype=np.int64)
        if classes.size == 0 or classes.min() < 0 or classes.max() >= DATASETS[dataset].num_classes:
            raise ValueError(f"traversable classes {classes.tolist()} must lie in 0…{DATASETS[dataset].num_classes - 1} "
                             f"({dataset})")
        self.run, self.dataset, self.input_size_hw = run, dataset, tuple(input_size_hw)
        self.traversable_classes, self.threshold = classes, threshold

    @classmethod
    def from_file(cls, path: str | Path, input_size_hw: tuple[int, int] = (240, 320),
                  traversable_classes: Sequence[int] = TRAVERSABLE_CLASSES, *, runtime: str = "auto",
                  threads: int | None = None, device: str = "cpu") -> DFormerV2Segmenter:
        """From an official checkpoint (run on ``runtime``: torch at any ``input_size_hw``, or onnxruntime on an
        export at that size cached by the checkpoint's hash) or an ``.onnx`` export (its own size)."""
        from egonav.runtime import apply_torch_threads, cached_export, choose_runtime

        path = Path(path)
        if path.suffix == ".onnx":
            run, dataset, size = onnx_logits_runner(path, threads)
            return cls(run, dataset, size, traversable_classes)
        if choose_runtime(runtime, "dformerv2") == "onnxruntime":
            from egonav.perception.dformerv2 import export_dformerv2_onnx, load_dformerv2

            height, width = input_size_hw
            export = cached_export(path, f"dformerv2-{height}x{width}",
                                   lambda out: export_dformerv2_onnx(load_dformerv2(path), out, height, width))
            run, dataset, size = onnx_logits_runner(export, threads)
            return cls(run, dataset, size, traversable_classes)
        import torch

        from egonav.perception.dformerv2 import load_dformerv2

        apply_torch_threads()
        if threads is not None:
            torch.set_num_threads(threads)
        model = load_dformerv2(path).to(device)

        def run(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return model.lowres_logits(torch.from_numpy(rgb).to(device), torch.from_numpy(depth).to(device)).cpu().numpy()

        return cls(run, model.dataset, input_size_hw, traversable_classes)

    def encode(self, rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network inputs (1, 3, h, w) for a frame, at the input size."""
        h, w = self.input_size_hw
        rgb, depth = resize_rgbd(rgb, depth, (w, h))
        return encode_rgb(rgb, DATASETS[self.dataset].bgr), encode_depth(depth)

    def reset(self) -> None:
        """Nothing to forget between episodes."""

    def segment(self, rgb: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None = None) -> Segmentation:
        check_rgbd(rgb, depth)
        logits = self.run(*self.encode(rgb, depth))[0]
        if logits.shape[0] != DATASETS[self.dataset].num_classes:
            raise ValueError(f"the network returned {logits.shape[0]} classes; {self.dataset} has "
                             f"{DATASETS[self.dataset].num_classes}")
        return segmentation_from_logits(logits, depth.shape, self.traversable_classes, self.threshold)


def onnx_logits_runner(path: str | Path, threads: int | None = None) -> tuple[LogitsRunner, str, tuple[int, int]]:
    """(runner, label set, input size) of a DFormerv2 ONNX export (its metadata names them)."""
    from egonav.onnx_io import ort_session

    session = ort_session(path, threads)
    meta = session.get_modelmeta().custom_metadata_map
    if meta.get("egonav_model") != "dformerv2":
        raise ValueError(f"{path}: not a DFormerv2 export of egonav (no egonav_model=dformerv2 metadata); "
                         "use the onnx segmenter for other models")
    size = (int(meta["height"]), int(meta["width"]))

    def run(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        return session.run(["logits"], {"rgb": rgb, "depth": depth})[0]

    return run, meta["dataset"], size


def dformerv2_segmenter(config: PerceptionConfig, camera=None, mount=None) -> DFormerV2Segmenter:
    """Registry factory of ``dformerv2``: ``config.checkpoint`` (.pth at the configured input size on
    ``config.runtime``, or an ``egonav export dformerv2`` .onnx), traversable classes from the configuration."""
    from egonav.perception import traversable_class_ids

    return DFormerV2Segmenter.from_file(config.checkpoint, (config.learned_input_height, config.learned_input_width),
                                        traversable_class_ids(config), runtime=config.runtime)


def check_dformerv2_export(model, path: str | Path, height: int, width: int, seed: int = 0) -> tuple[float, float]:
    """(largest |Δlogit|, argmax agreement) of onnxruntime against the torch ``model`` for its export at
    ``path`` on one random (height, width) input."""
    import torch

    rng = np.random.default_rng(seed)
    rgb, depth = (rng.standard_normal((1, 3, height, width)).astype(np.float32) for _ in range(2))
    with torch.no_grad():
        reference = model.lowres_logits(torch.from_numpy(rgb), torch.from_numpy(depth)).numpy()
    exported = onnx_logits_runner(path)[0](rgb, depth)
    return float(np.abs(reference - exported).max()), float((reference.argmax(1) == exported.argmax(1)).mean())
