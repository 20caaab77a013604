"""ViNT and NoMaD: ``train vint|nomad``, ``export vint``, ``export nomad``, ``export vint-sim|nomad-sim``."""

from __future__ import annotations

from pathlib import Path

import click

from egonav.cli._common import path_option
from egonav.cli.models import export_checked, export_group, train_group
from egonav.files import require_writable

__all__ = ["export_nomad", "export_nomad_sim", "export_vint", "export_vint_sim", "train_nomad_command",
           "train_vint_command"]


def _network_command(kind: str, official_rate: float):
    """The ``train vint`` / ``train nomad`` command (the same options for both)."""

    name = "ViNT" if kind == "vint" else "NoMaD"
    extra = " (goal masking, diffusion loss, moving average)" if kind == "nomad" else ""

    @train_group.command(kind, help=f"Train {name} with the official losses and goal sampling{extra}.")
    @path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
                 help="A folder written by `egonav dataset export`.")
    @path_option("--out", "out_file", required=True, dir_okay=False,
                 help="Checkpoint; training resumes from it when it exists.")
    @click.option("--size", type=click.Choice(["released", "sim"]), default="released", show_default=True,
                  help="released: the official configuration; sim: the smaller one of the shipped "
                       f"{kind}-sim (docs/prediction.md).")
    @click.option("--epochs", type=click.IntRange(min=1), default=2, show_default=True)
    @click.option("--batch", type=click.IntRange(min=1), default=64, show_default=True)
    @click.option("--run", "run", type=click.IntRange(min=1), default=8, show_default=True,
                  help="Consecutive samples per run; each frame of a run is encoded once per batch.")
    @click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:0, …")
    @click.option("--lr", type=click.FloatRange(min=0.0, min_open=True), default=official_rate, show_default=True,
                  help="AdamW learning rate (the official one); also applied when resuming, for a step decay.")
    @click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
    def command(data_dir: Path, out_file: Path, size: str, epochs: int, batch: int, run: int, device: str, lr: float,
                seed: int) -> None:
        from egonav.prediction.training_vint import SIM_ARCHITECTURES, NetworkTrainConfig, train_network

        require_writable(out_file)
        config = NetworkTrainConfig(model=kind, epochs=epochs, batch=batch, run=run, lr=lr, seed=seed, device=device,
                                    architecture=SIM_ARCHITECTURES[kind] if size == "sim" else {})
        train_network(data_dir, out_file, config, log=click.echo)

    return command


train_vint_command = _network_command("vint", 5e-4)
train_nomad_command = _network_command("nomad", 1e-4)


@export_group.command("vint")
@click.option("--checkpoint", required=True,
              help="A ViNT: the official .pth or a state_dict, an `egonav train vint` checkpoint, a vint-sim "
                   ".safetensors file or 'vint-sim' for the shipped weights.")
@path_option("--out", "out_file", required=True, dir_okay=False)
def export_vint(checkpoint: str, out_file: Path) -> None:
    """Write a ViNT checkpoint as ONNX (inputs obs, goal; outputs distance, actions) checked against torch
    (vint-sim weights record their metres per unit in the ONNX metadata)."""
    from egonav.prediction.sim_networks import load_any_network

    require_writable(out_file)
    export_checked(*load_any_network("vint", checkpoint), out_file)


@export_group.command("nomad")
@click.option("--checkpoint", required=True,
              help="A NoMaD: its state_dict (.pth), an `egonav train nomad` checkpoint, a nomad-sim .safetensors "
                   "file or 'nomad-sim' for the shipped weights.")
@path_option("--out", "out_dir", required=True, file_okay=False)
def export_nomad(checkpoint: str, out_dir: Path) -> None:
    """Write NoMaD as vision_encoder.onnx, noise_pred.onnx and dist_pred.onnx in a folder, checked against torch."""
    from egonav.prediction.onnx_nomad import check_nomad_export, export_nomad_onnx
    from egonav.prediction.sim_networks import load_any_network

    require_writable(out_dir)
    model, _ = load_any_network("nomad", checkpoint)
    export_nomad_onnx(model, out_dir)
    click.echo(f"wrote {out_dir}/{{vision_encoder,noise_pred,dist_pred}}.onnx; onnxruntime vs torch on random "
               f"inputs: max |difference| {check_nomad_export(model, out_dir):.2e}")


def _sim_export_command(kind: str):
    """The ``export vint-sim`` / ``export nomad-sim`` command."""

    name = "ViNT" if kind == "vint" else "NoMaD"

    @export_group.command(f"{kind}-sim", help=f"Write a trained {name} as float16 safetensors with its training facts "
                                              f"(the shipped {kind}-sim format).")
    @path_option("--checkpoint", required=True, dir_okay=False, exists=True,
                 help=f"A checkpoint written by `egonav train {kind}`.")
    @path_option("--data", "data_dir", required=True, file_okay=False, exists=True,
                 help="The dataset it was trained on (its dataset.yaml is recorded in the metadata).")
    @path_option("--out", "out_file", required=True, dir_okay=False)
    def command(checkpoint: Path, data_dir: Path, out_file: Path) -> None:
        from egonav.prediction.sim_networks import write_sim_network
        from egonav.sim.dataset import read_dataset_info

        require_writable(out_file)
        path = write_sim_network(checkpoint, out_file, read_dataset_info(data_dir), kind)
        click.echo(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")

    return command


export_vint_sim = _sim_export_command("vint")
export_nomad_sim = _sim_export_command("nomad")
