"""Waypoint predictor speed on this machine (batch 1): GNM and ViNT in torch and onnxruntime, NoMaD's navigation
step (encoder, 8 samples × 10 DDPM steps) in torch, a navigate-loop cycle of the vint-sim and nomad-sim sizes
(one new frame, temporal distances to 9 map views, one prediction) with the network whole and split at its
frame encoder, and the weight-free default.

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
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, NoMaD, NoMaDRunner, torch_parts

    nomad = NoMaDRunner(torch_parts(NoMaD().eval()))
    nomad_obs = preprocess_frames([query.image] * 4, NOMAD_IMAGE_SIZE, crop=False)
    nomad_goal = preprocess_frames([query.image], NOMAD_IMAGE_SIZE, crop=False)
    rows.append((f"NoMaD navigation step (8 samples, 10 steps), torch ({args.threads} threads)",
                 time_ms(lambda: nomad(nomad_obs, nomad_goal), 10)[0], "report"))
    predictor = GnmPredictor(run_torch)
    for i in range(6):
        predictor.push(query.image, 0.25 * i)
    rows.append(("GNM predict incl. preprocessing of 7 frames, torch", time_ms(lambda: predictor.predict(query), 20)[0], "report"))
    rows += navigate_cycles(rng, args.threads)
    print("| predictor | median | target |")
    print("|---|---|---|")
    for name, ms, target in rows:
        print(f"| {name} | {ms:.3f} ms | {target} |")


def navigate_cycles(rng: np.random.Generator, threads: int) -> list[tuple[str, float, str]]:
    """One cycle of the navigate loop per call: a new camera frame, distances to 9 views, one prediction."""
    import torch

    from egonav.prediction import PredictionConfig
    from egonav.prediction.factored import factored_nomad_parts, factored_vint_runner
    from egonav.prediction.gnm import GnmPredictor, torch_runner
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, NoMaDRunner, torch_parts
    from egonav.prediction.sim_networks import build_network
    from egonav.prediction.training_vint import SIM_ARCHITECTURES

    views = [rng.integers(0, 255, (240, 320, 3), dtype=np.uint8) for _ in range(9)]
    camera = [rng.integers(0, 255, (240, 320, 3), dtype=np.uint8) for _ in range(64)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("vint", "nomad"):
            model = build_network(kind, SIM_ARCHITECTURES[kind]).eval()
            weights = Path(tmp) / f"{kind}.pt"
            torch.save(model.state_dict(), weights)
            config = PredictionConfig(context_size=model.context_size if kind == "vint" else 3)
            size = {"image_size": NOMAD_IMAGE_SIZE} if kind == "nomad" else {}
            runners = {"whole": torch_runner(model) if kind == "vint" else NoMaDRunner(torch_parts(model))}
            for runtime in ("torch", "onnxruntime"):
                runners[f"split, {runtime}"] = (factored_vint_runner(model, runtime, weights) if kind == "vint" else
                                                NoMaDRunner(factored_nomad_parts(model, runtime, weights)))
            for label, runner in runners.items():
                predictor = GnmPredictor(runner, config, crop=False, **size)
                clock = iter(range(10**6))

                def cycle():
                    k = next(clock)
                    predictor.push(camera[k % len(camera)], 0.25 * k)
                    predictor.distances(views)
                    predictor.predict(SubgoalQuery(views[4], Pose2D(0, 0, 0), Pose2D(1, 0, 0)))

                rows.append((f"{kind}-sim navigate cycle (9 views), {label} ({threads} threads)", time_ms(cycle, 10)[0],
                             "report"))
    return rows


if __name__ == "__main__":
    main()
