"""Waypoint predictor speed on this machine (batch 1): GNM in torch and onnxruntime, and the weight-free default.

Usage: python benchmarks/prediction_speed.py [--threads 2]
GNM runs with untrained weights: the arithmetic, and so the time, equals the released model's.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from timing import time_ms

from egonav.geometry import Pose2D
from egonav.prediction.base import SubgoalQuery
from egonav.prediction.map_poses import MapPosePredictor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    query = SubgoalQuery(rng.integers(0, 255, (240, 320, 3), dtype=np.uint8), Pose2D(0, 0, 0), Pose2D(1, 0.2, 0.1))
    rows = [("map-poses (weight-free default), poses only", time_ms(lambda: MapPosePredictor().predict(query), 1000)[0],
             "≤ 0.1 ms")]
    compass = MapPosePredictor(fx=160.0)
    compass.push(query.image, 0.0)
    with_image = SubgoalQuery(query.image, query.matched_pose, query.subgoal_pose, np.roll(query.image, 7, axis=1))
    rows.append(("map-poses with the visual compass (320×240)", time_ms(lambda: compass.predict(with_image), 300)[0],
                 "≤ 0.1 ms"))
    import torch

    from egonav.prediction.gnm import GNM, GnmPredictor, preprocess_frames, torch_runner
    from egonav.prediction.onnx_gnm import export_gnm_onnx, onnx_runner

    torch.set_num_threads(args.threads)
    model = GNM().eval()
    obs = preprocess_frames([query.image] * 6)
    goal = preprocess_frames([query.image])
    run_torch = torch_runner(model)
    rows.append((f"GNM forward, torch ({args.threads} threads)", time_ms(lambda: run_torch(obs, goal), 30)[0], "report"))
    with tempfile.TemporaryDirectory() as tmp:
        path = export_gnm_onnx(model, Path(tmp) / "gnm.onnx")
        run_ort = onnx_runner(path, threads=args.threads)
        rows.append((f"GNM forward, onnxruntime ({args.threads} threads)", time_ms(lambda: run_ort(obs, goal), 30)[0], "report"))
    predictor = GnmPredictor(run_torch)
    for i in range(6):
        predictor.push(query.image, 0.25 * i)
    rows.append(("GNM predict incl. preprocessing of 7 frames, torch", time_ms(lambda: predictor.predict(query), 20)[0], "report"))
    print("| predictor | median | target |")
    print("|---|---|---|")
    for name, ms, target in rows:
        print(f"| {name} | {ms:.3f} ms | {target} |")


if __name__ == "__main__":
    main()
