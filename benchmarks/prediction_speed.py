"""Waypoint predictor speed on this machine (batch 1): GNM and ViNT in torch and onnxruntime, NoMaD's navigation
step (encoder, 8 samples × 10 DDPM steps) in torch, and the weight-free default.

Usage: python benchmarks/prediction_speed.py [--threads 2]
The networks run with untrained weights: the arithmetic, and so the time, equals the released models'.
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
        from egonav.prediction.vint import ViNT

        vint = ViNT().eval()
        run_vint = torch_runner(vint)
        rows.append((f"ViNT forward, torch ({args.threads} threads)", time_ms(lambda: run_vint(obs, goal), 20)[0], "report"))
        vint_ort = onnx_runner(export_gnm_onnx(vint, Path(tmp) / "vint.onnx"), threads=args.threads)
        rows.append((f"ViNT forward, onnxruntime ({args.threads} threads)", time_ms(lambda: vint_ort(obs, goal), 20)[0],
                     "report"))
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, NoMaD, NoMaDRunner

    nomad = NoMaDRunner(NoMaD().eval())
    nomad_obs = preprocess_frames([query.image] * 4, NOMAD_IMAGE_SIZE, crop=False)
    nomad_goal = preprocess_frames([query.image], NOMAD_IMAGE_SIZE, crop=False)
    rows.append((f"NoMaD navigation step (8 samples, 10 steps), torch ({args.threads} threads)",
                 time_ms(lambda: nomad(nomad_obs, nomad_goal), 10)[0], "report"))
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
