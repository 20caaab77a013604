"""Learned models: ``egonav segment``, ``dataset export``, ``train gnm``, ``evaluate predictors``, ``export gnm|dformerv2|gnm-sim``."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from egonav.cli._common import csv_list, path_option, size_hw
from egonav.files import require_writable

__all__ = ["dataset_group", "evaluate_group", "export_group", "segment", "train_group"]


@click.command("segment")
@click.option("--backend", default="ground-plane", show_default=True,
              help="A segmenter of egonav.perception.SEGMENTERS (ground-plane, dformerv2, onnx, …).")
@path_option("--checkpoint", default=None, dir_okay=False, exists=True,
             help="dformerv2: the official .pth or an `egonav export dformerv2` .onnx; onnx: the model.")
@click.option("--traversable-classes", default="", help="Comma-separated traversable class ids (onnx: required; "
              "dformerv2: default 1,19 = floor, floor mat).")
@click.option("--input-size", default="240x320", show_default=True,
              help="HxW the dformerv2 checkpoint runs at in torch (ONNX exports have their own).")
@path_option("--rgb", "rgb_path", required=True, dir_okay=False, exists=True)
@path_option("--depth", "depth_path", required=True, dir_okay=False, exists=True,
             help="Depth as .npy (metres) or 16-bit PNG (millimetres).")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--hfov", type=float, default=90.0, show_default=True, help="Horizontal field of view (deg).")
@click.option("--camera-height", type=float, default=0.88, show_default=True, help="Camera height above the floor (m).")
@click.option("--pitch", type=float, default=20.0, show_default=True, help="Camera pitch below the horizon (deg).")
def segment(backend: str, checkpoint: Path | None, traversable_classes: str, input_size: str, rgb_path: Path,
            depth_path: Path, out_dir: Path, hfov: float, camera_height: float, pitch: float) -> None:
    """Segment one RGB-D frame: traversable mask and confidence (and the class map) as PNG and NPY."""
    from PIL import Image

    from egonav.geometry import CameraMount, PinholeCamera
    from egonav.perception import PerceptionConfig, make_segmenter
    from egonav.topomap.io import read_depth, read_rgb

    require_writable(out_dir)
    rgb, depth = read_rgb(rgb_path), read_depth(depth_path)
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth is {depth.shape[1]}×{depth.shape[0]}, the image {rgb.shape[1]}×{rgb.shape[0]}")
    if backend == "onnx" and not traversable_classes:
        raise ValueError("the onnx backend needs --traversable-classes")
    height, width = size_hw(input_size)
    overrides = {"traversable_classes": ",".join(csv_list(traversable_classes))} if traversable_classes else {}
    config = PerceptionConfig(segmenter=backend, checkpoint=str(checkpoint or ""), learned_input_height=height,
                              learned_input_width=width, **overrides)
    camera = PinholeCamera.from_fov(rgb.shape[1], rgb.shape[0], hfov)
    result = make_segmenter(config, camera, CameraMount(height_m=camera_height, pitch_down_deg=pitch)).segment(rgb, depth)
    out_dir.mkdir(parents=True, exist_ok=True)
    np.save(out_dir / "traversable.npy", result.traversable)
    np.save(out_dir / "confidence.npy", result.confidence)
    Image.fromarray((result.traversable * 255).astype(np.uint8)).save(out_dir / "traversable.png")
    Image.fromarray(np.round(result.confidence * 255).astype(np.uint8)).save(out_dir / "confidence.png")
    written = "traversable and confidence"
    if result.classes is not None:
        np.save(out_dir / "classes.npy", result.classes)
        Image.fromarray(result.classes.astype(np.uint8)).save(out_dir / "classes.png")
        written += " and classes"
    click.echo(f"wrote {written} (.png, .npy) to {out_dir}: {result.traversable.mean():.0%} of pixels traversable")


@click.group("dataset")
def dataset_group() -> None:
    """Training data from the simulator."""


@dataset_group.command("export")
@click.option("--scenes", type=click.IntRange(min=1), required=True, help="Number of scenes (families in turn).")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--per-scene", type=click.IntRange(min=1), default=2, show_default=True, help="Trajectories per scene.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Varies the drives.")
@click.option("--held-out", is_flag=True, help="Use the held-out evaluation scenes (seeds 5000 on) instead of the training scenes (1000 on).")
@click.option("--swerving", is_flag=True,
              help="Drive by pure pursuit with frequent swerves that are steered back (far more turning frames).")
def dataset_export(scenes: int, out_dir: Path, per_scene: int, seed: int, held_out: bool, swerving: bool) -> None:
    """Drive the simulator and write trajectories in the GNM/ViNT training layout (resumable)."""
    from tqdm import tqdm

    from egonav.sim.dataset import export_dataset

    require_writable(out_dir)
    bar = tqdm(total=scenes * per_scene, unit="trajectory")
    folders = export_dataset(out_dir, scenes, trajectories_per_scene=per_scene, seed=seed,
                             held_out=held_out, swerving=swerving,
                             progress=lambda message: (bar.update(1), bar.set_postfix_str(message)))
    bar.close()
    click.echo(f"{len(folders)} trajectories in {out_dir} (see {out_dir / 'dataset.yaml'})")


@click.group("train")
def train_group() -> None:
    """Train learned models (torch; CPU or GPU)."""


@train_group.command("gnm")
@path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
             help="A folder written by `egonav dataset export` (or the official layout with a dataset.yaml).")
@path_option("--out", "out_file", required=True, dir_okay=False, help="Checkpoint; training resumes from it when it exists.")
@click.option("--epochs", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=64, show_default=True)
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:0, …")
@click.option("--lr", type=click.FloatRange(min=0.0, min_open=True), default=7e-4, show_default=True,
              help="Adam learning rate (the official 7e-4); also applied when resuming, for a step decay.")
@click.option("--official-start", is_flag=True,
              help="Default initialisation of the heads and the full rate from the first step (the official "
                   "start) instead of heads at the label means and a 300-step warm-up.")
@click.option("--init", "init", default=None,
              help="Fine-tune: start from these weights ('gnm-sim' or a GNM file) instead of a fresh network.")
def train_gnm_command(data_dir: Path, out_file: Path, epochs: int, batch: int, device: str, lr: float,
                      official_start: bool, init: str | None) -> None:
    """Train GNM with the official losses and goal sampling."""
    from egonav.prediction.training import OFFICIAL_START, TrainConfig, train_gnm

    if init is not None and official_start:
        raise click.BadParameter("a fine-tune keeps its initial weights; --official-start applies to a fresh start",
                                 param_hint="--init")
    config = TrainConfig(epochs=epochs, batch=batch, device=device, lr=lr, init=init,
                         **(OFFICIAL_START if official_start else {}))
    require_writable(out_file)
    train_gnm(data_dir, out_file, config, log=click.echo)


@click.group("evaluate")
def evaluate_group() -> None:
    """Evaluate learned models on held-out simulator data."""


@evaluate_group.command("predictors")
@path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
             help="Held-out drives (`egonav dataset export --held-out`).")
@click.option("--checkpoint", default="gnm-sim", show_default=True,
              help="A GNM: 'gnm-sim' (shipped), a gnm-sim .safetensors file or an `egonav train gnm` checkpoint.")
@click.option("--vint", "vint", default=None,
              help="Also a ViNT: 'vint-sim' (shipped), a vint-sim .safetensors file or an `egonav train vint` checkpoint.")
@click.option("--nomad", "nomad", default=None,
              help="Also a NoMaD: 'nomad-sim' (shipped), a nomad-sim .safetensors file or an `egonav train nomad` checkpoint.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seeds the goal distances (and NoMaD's samples).")
def evaluate_predictors_cmd(data_dir: Path, checkpoint: str, vint: str | None, nomad: str | None, seed: int) -> None:
    """Waypoint error and distance-head accuracy of a GNM (and a ViNT and a NoMaD) beside straight-ahead and
    map-pose predictors."""
    from egonav.prediction.evaluation import NetworkUnderTest, format_table, run_evaluation
    from egonav.prediction.gnm_sim import load_any_gnm
    from egonav.prediction.sim_networks import load_any_network

    model, spacing = load_any_gnm(checkpoint)
    if spacing is None:
        raise ValueError(f"{checkpoint}: records no metric waypoint spacing (give a gnm-sim file or an "
                         "`egonav train gnm` checkpoint)")
    networks = [NetworkUnderTest(_short(checkpoint), "gnm", model, spacing)]
    for kind, source in (("vint", vint), ("nomad", nomad)):
        if source is not None:
            networks.append(NetworkUnderTest(_short(source), kind, *load_any_network(kind, source)))
    click.echo(format_table(run_evaluation(data_dir, networks, spacing, seed)))


def _short(source: str) -> str:
    return source if not source.endswith((".safetensors", ".pt", ".pth")) else Path(source).name


@click.group("export")
def export_group() -> None:
    """Export learned models to ONNX."""


@export_group.command("gnm")
@click.option("--checkpoint", required=True,
              help="GNM checkpoint: the official .pth or a state_dict, a gnm-sim .safetensors file, or "
                   "'gnm-sim' for the shipped weights.")
@path_option("--out", "out_file", required=True, dir_okay=False)
def export_gnm(checkpoint: str, out_file: Path) -> None:
    """Write a GNM checkpoint as ONNX and check it against torch (gnm-sim weights record their metres
    per unit in the ONNX metadata)."""
    from egonav.prediction.gnm_sim import load_any_gnm

    require_writable(out_file)
    export_checked(*load_any_gnm(checkpoint), out_file)


def export_checked(model, metres_per_unit: float | None, out_file: Path) -> None:
    """Write a GNM or a ViNT (the same inputs and outputs) as ONNX and print its gap to torch."""
    from egonav.prediction.onnx_gnm import check_gnm_export, export_gnm_onnx

    export_gnm_onnx(model, out_file, metres_per_unit=metres_per_unit)
    click.echo(f"wrote {out_file}; onnxruntime vs torch on a random input: max |difference| "
               f"{check_gnm_export(model, out_file):.2e}")


@export_group.command("dformerv2")
@path_option("--checkpoint", required=True, dir_okay=False, exists=True, help="An official DFormerv2 checkpoint (.pth).")
@click.option("--input-size", default="240x320", show_default=True, help="HxW the exported model runs at.")
@path_option("--out", "out_file", required=True, dir_okay=False)
def export_dformerv2(checkpoint: Path, input_size: str, out_file: Path) -> None:
    """Write a DFormerv2 checkpoint as ONNX for one input size (fixed NMF bases), checked against torch."""
    from egonav.perception.dformerv2 import export_dformerv2_onnx, load_dformerv2
    from egonav.perception.dformerv2_segmenter import check_dformerv2_export

    height, width = size_hw(input_size)
    require_writable(out_file)
    model = load_dformerv2(checkpoint)
    export_dformerv2_onnx(model, out_file, height, width)
    gap, agree = check_dformerv2_export(model, out_file, height, width)
    click.echo(f"wrote {out_file} (DFormerv2-{model.variant} {model.dataset}, {height}×{width}); onnxruntime vs "
               f"torch on a random input: max |Δlogit| {gap:.2e}, argmax agreement {agree:.1%}")


@export_group.command("gnm-sim")
@path_option("--checkpoint", required=True, dir_okay=False, exists=True, help="A checkpoint written by `egonav train gnm`.")
@path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
             help="The dataset it was trained on (its dataset.yaml is recorded in the metadata).")
@path_option("--out", "out_file", required=True, dir_okay=False)
def export_gnm_sim(checkpoint: Path, data_dir: Path, out_file: Path) -> None:
    """Write a trained GNM as float16 safetensors with its training facts (the shipped gnm-sim format)."""
    from egonav.prediction.gnm_sim import write_gnm_sim
    from egonav.sim.dataset import read_dataset_info

    require_writable(out_file)
    path = write_gnm_sim(checkpoint, out_file, read_dataset_info(data_dir))
    click.echo(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
