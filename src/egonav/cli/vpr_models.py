"""Learned place recognition (vpr-sim): ``dataset export-vpr``, ``train vpr``, ``evaluate vpr``, ``export vpr-sim``."""

from __future__ import annotations

from pathlib import Path

import click

from egonav.cli._common import csv_list, path_option
from egonav.cli.models import dataset_group, evaluate_group, export_group, train_group
from egonav.files import require_writable

__all__ = ["dataset_export_vpr", "evaluate_vpr_cmd", "export_vpr_sim", "train_vpr_command"]


@dataset_group.command("export-vpr")
@click.option("--scenes", type=click.IntRange(min=1), required=True, help="Number of scenes (families in turn).")
@path_option("--out", "out_dir", required=True, file_okay=False)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Varies the tours and views.")
@click.option("--held-out", is_flag=True, help="Use the held-out scenes (seeds 5000 on) instead of the training scenes (1000 on).")
@click.option("--spacing", type=click.FloatRange(min=0.05), default=1.0, show_default=True,
              help="Distance between places along each mapping tour (m).")
def dataset_export_vpr(scenes: int, out_dir: Path, seed: int, held_out: bool, spacing: float) -> None:
    """Render views around the scenes' mapping tours for place-recognition training (resumable)."""
    from tqdm import tqdm

    from egonav.sim.vpr_dataset import VprSampling, export_vpr_dataset

    require_writable(out_dir)
    bar = tqdm(total=scenes, unit="scene")
    folders = export_vpr_dataset(out_dir, scenes, seed=seed, held_out=held_out, sampling=VprSampling(place_spacing_m=spacing),
                                 progress=lambda name: (bar.update(1), bar.set_postfix_str(name)))
    bar.close()
    click.echo(f"{len(folders)} scenes in {out_dir} (see {out_dir / 'dataset.yaml'})")


@train_group.command("vpr")
@path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
             help="A folder written by `egonav dataset export-vpr`.")
@path_option("--out", "out_file", required=True, dir_okay=False, help="Checkpoint; training resumes from it when it exists.")
@click.option("--epochs", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=8, show_default=True,
              help="Places per scene in a batch (4 scenes per batch, all images of each place).")
@click.option("--run", "run_length", type=click.IntRange(min=1), default=1, show_default=True,
              help="The places of a scene are drawn as runs of this many consecutive places along its tour.")
@click.option("--negative-radius", type=click.FloatRange(min=0.0, min_open=True), default=2.0, show_default=True,
              help="Two images of a scene farther apart than this are a negative pair (m).")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:0, …")
@click.option("--lr", type=click.FloatRange(min=0.0, min_open=True), default=1e-3, show_default=True, help="AdamW peak rate.")
def train_vpr_command(data_dir: Path, out_file: Path, epochs: int, batch: int, run_length: int,
                      negative_radius: float, device: str, lr: float) -> None:
    """Train vpr-sim (small CNN + MixVPR aggregator) with the multi-similarity loss and MixVPR's mining."""
    from egonav.vpr.training import VprTrainConfig, train_vpr

    require_writable(out_file)
    config = VprTrainConfig(epochs=epochs, places_per_scene=batch, run_length=run_length,
                            negative_radius_m=negative_radius, device=device, lr=lr)
    train_vpr(data_dir, out_file, config, log=click.echo)


@evaluate_group.command("vpr")
@click.option("--backend", "backends", default="vpr-sim,hog,thumbnail", show_default=True,
              help="Comma-separated descriptor backends, compared on the same queries.")
@click.option("--checkpoint", default="", help="Weights of the learned backend(s) (vpr-sim: default the shipped ones).")
@click.option("--families", default="apartment,corridor,office,bedroom,playroom", show_default=True)
@click.option("--seeds", default="5000,5001", show_default=True,
              help="Scene seeds (each family with each seed); 5000 on are held out from all training data.")
@click.option("--offset", type=click.FloatRange(min=0.0), default=0.3, show_default=True,
              help="Lateral offset of the queries from the mapping path (m, alternate sides).")
@click.option("--yaw", type=click.FloatRange(min=0.0, max=90.0), default=20.0, show_default=True,
              help="Heading change of the queries (deg, alternately left and right).")
@click.option("--lighting-shift", is_flag=True, help="Render the queries under the shifted lighting.")
@path_option("--json", "json_out", default=None, dir_okay=False, help="Also write the records as JSON.")
def evaluate_vpr_cmd(backends: str, checkpoint: str, families: str, seeds: str, offset: float, yaw: float,
                     lighting_shift: bool, json_out: Path | None) -> None:
    """Recall@1 (exact, ±1, ±2 nodes) of descriptor backends: single images, window tracking, sequences."""
    import json

    from egonav.files import atomic_write
    from egonav.vpr import VprConfig
    from egonav.vpr.evaluation import QueryConditions, evaluate_vpr, format_recall_table

    configs = {name: VprConfig(backend=name, checkpoint=checkpoint if name in ("vpr-sim", "mixvpr") else "")
               for name in csv_list(backends)}
    scenes = [(family, int(seed)) for family in csv_list(families) for seed in csv_list(seeds)]
    conditions = QueryConditions(offset_m=offset, yaw_deg=yaw, lighting_shift=lighting_shift)
    if json_out is not None:
        require_writable(json_out)
    records = evaluate_vpr(configs, scenes, conditions, log=click.echo)
    click.echo(f"\nrecall@1, {len(scenes)} scenes, queries {conditions.describe()}\n")
    click.echo(format_recall_table(records))
    if json_out is not None:
        with atomic_write(json_out, "w") as f:
            json.dump(records, f, indent=1)


@export_group.command("vpr-sim")
@path_option("--checkpoint", required=True, dir_okay=False, exists=True, help="A checkpoint written by `egonav train vpr`.")
@path_option("--out", "out_file", required=True, dir_okay=False,
             help="The .safetensors file; its ONNX export is written beside it (same name, .onnx).")
def export_vpr_sim(checkpoint: Path, out_file: Path) -> None:
    """Write a trained vpr-sim network as float32 safetensors (the shipped format) and as ONNX, checked
    against each other."""
    from egonav.vpr.vpr_sim import check_vpr_sim_export, export_vpr_sim_checkpoint

    require_writable(out_file)
    onnx_file = export_vpr_sim_checkpoint(checkpoint, out_file)
    click.echo(f"wrote {out_file} ({out_file.stat().st_size / 1e6:.1f} MB) and {onnx_file}; onnxruntime vs "
               f"torch descriptors: max |difference| {check_vpr_sim_export(out_file, onnx_file):.2e}")
