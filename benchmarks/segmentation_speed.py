"""DFormerv2 CPU speed (batch 1) per size and input resolution, in torch and onnxruntime, beside the
weight-free ground-plane segmenter.

Usage: python benchmarks/segmentation_speed.py [--threads 2] [--sizes S,B,L] [--resolutions 240x320,480x640]
       [--onnx-sizes S] [--repeats 5]
The networks run with untrained weights: the arithmetic, and so the time, equals the released models'.
Times are the network plus the input encoding and the logits → mask step (``DFormerV2Segmenter.segment``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from timing import time_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--sizes", default="S,B,L")
    parser.add_argument("--resolutions", default="240x320,480x640")
    parser.add_argument("--onnx-sizes", default="S", help="sizes also exported to ONNX and timed in onnxruntime")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    import torch

    from egonav.geometry import CameraMount, PinholeCamera
    from egonav.perception.dformerv2 import DFormerV2, export_dformerv2_onnx
    from egonav.perception.dformerv2_segmenter import DFormerV2Segmenter, onnx_logits_runner
    from egonav.perception.ground_plane import GroundPlaneSegmenter

    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    rows = []
    for res in args.resolutions.split(","):
        h, w = (int(v) for v in res.split("x"))
        rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        depth = np.linspace(0.5, 4.0, h, dtype=np.float32)[:, None].repeat(w, 1)
        ground = GroundPlaneSegmenter(PinholeCamera.from_fov(w, h, 90.0), CameraMount(pitch_down_deg=20.0))
        rows.append(("ground-plane (weight-free)", res, "numpy", time_ms(lambda: ground.segment(rgb, depth), 20)[0]))
        for size in args.sizes.split(","):
            model = DFormerV2(size, "NYUDepthv2").eval()

            def run(r, d, model=model):
                with torch.no_grad():
                    return model.lowres_logits(torch.from_numpy(r), torch.from_numpy(d)).numpy()

            seg = DFormerV2Segmenter(run, "NYUDepthv2", (h, w))
            rows.append((f"DFormerv2-{size}", res, "torch", time_ms(lambda: seg.segment(rgb, depth), args.repeats)[0]))
            if size in args.onnx_sizes.split(","):
                with tempfile.TemporaryDirectory() as tmp:
                    path = export_dformerv2_onnx(model, Path(tmp) / "m.onnx", h, w)
                    onnx_run, dataset, size_hw = onnx_logits_runner(path, args.threads)
                    onnx_seg = DFormerV2Segmenter(onnx_run, dataset, size_hw)
                    rows.append((f"DFormerv2-{size}", res, "onnxruntime",
                                 time_ms(lambda: onnx_seg.segment(rgb, depth), args.repeats)[0]))
            print(f"  done {size} at {res}", flush=True)
    print(f"\nSegmentation, batch 1, {args.threads} threads, median of {args.repeats} (ground plane: 20)\n")
    print("| segmenter | input H×W | runtime | ms |")
    print("|---|---|---|---|")
    for name, res, runtime, ms in rows:
        print(f"| {name} | {res.replace('x', '×')} | {runtime} | {ms:.0f} |")


if __name__ == "__main__":
    main()
