"""The ``egonav`` command line."""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np

from egonav import __version__
from egonav.config import PRESETS, dump_config, load_config, missing_stages, preset
from egonav.params import ConfigError
from egonav.topomap import (
    MapBuildConfig,
    MapFormatError,
    RecordingError,
    build_topomap,
    load_topomap,
    read_recording,
    save_topomap,
)


def _fail(message: str) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="egonav")
def main() -> None:
    """egonav: image-goal navigation on a topological map."""


@main.group("map")
def map_group() -> None:
    """Build and inspect topological maps."""


@map_group.command("build")
@click.option("--images", "images_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of RGB images.")
@click.option("--poses", "poses_csv", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="CSV with columns image,timestamp,x,y,yaw[,depth][,sequence] (metres, radians).")
@click.option("--depth", "depth_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of depth images (16-bit PNG in mm, or .npy in metres).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Map folder to write (replaced atomically if it exists).")
@click.option("--node-spacing", type=float, default=MapBuildConfig().node_spacing_m, show_default=True,
              help="Travel between kept frames (m).")
@click.option("--merge-radius", type=float, default=MapBuildConfig().merge_radius_m, show_default=True,
              help="Frames this close to an existing node merge into it as another view (m).")
def map_build(images_dir: Path, poses_csv: Path, depth_dir: Path | None, out_dir: Path,
              node_spacing: float, merge_radius: float) -> None:
    """Build a map from a folder of images and a CSV of poses."""
    try:
        config = MapBuildConfig(node_spacing_m=node_spacing, merge_radius_m=merge_radius)
        sequences = read_recording(images_dir, poses_csv, depth_dir)
        topomap = build_topomap(sequences, config)
    except (ConfigError, RecordingError, ValueError) as err:
        _fail(str(err))
    save_topomap(topomap, out_dir)
    frames = sum(len(s) for s in sequences)
    click.echo(f"wrote {out_dir}: {topomap.num_nodes} nodes, {len(topomap.views)} views, "
               f"{topomap.num_edges} edges from {frames} frames in {len(sequences)} sequence(s)")


@map_group.command("info")
@click.argument("map_dir", type=click.Path(path_type=Path))
def map_info(map_dir: Path) -> None:
    """Summarise a map: nodes, edges, views, components, extent."""
    try:
        topomap = load_topomap(map_dir)
    except MapFormatError as err:
        _fail(str(err))
    labels = topomap.components()
    sizes = np.bincount(labels)
    views_per_node = np.bincount(topomap.view_node, minlength=topomap.num_nodes)
    xy = topomap.poses[:, :2]
    h, w = topomap.views[0].rgb.shape[:2]
    has_depth = sum(v.depth is not None for v in topomap.views)
    click.echo(f"map:         {map_dir}")
    click.echo(f"nodes:       {topomap.num_nodes}")
    click.echo(f"edges:       {topomap.num_edges}")
    click.echo(f"views:       {len(topomap.views)} ({int((views_per_node > 1).sum())} nodes with more than one view,"
               f" at most {int(views_per_node.max())}); {has_depth} with depth; images {w}×{h}")
    click.echo(f"sequences:   {len({v.sequence for v in topomap.views})}")
    click.echo(f"components:  {len(sizes)} (sizes {sorted(sizes.tolist(), reverse=True)[:10]})")
    click.echo(f"extent:      x {xy[:, 0].min():.2f} .. {xy[:, 0].max():.2f} m, "
               f"y {xy[:, 1].min():.2f} .. {xy[:, 1].max():.2f} m")
    d = topomap.descriptors
    click.echo(f"descriptors: {'none' if d is None else f'{d.backend}, {d.dim}-d'}")


def _backend_options(f):
    from egonav.vpr import BACKENDS, VprConfig

    f = click.option("--checkpoint", type=click.Path(dir_okay=False, path_type=Path), default=None,
                     help="Checkpoint of a learned backend (mixvpr).")(f)
    return click.option("--backend", type=click.Choice(list(BACKENDS)), default=VprConfig().backend, show_default=True,
                        help="Descriptor backend.")(f)


def _make_backend(backend: str, checkpoint: Path | None):
    from egonav.vpr import make_backend

    try:
        return make_backend(backend, str(checkpoint) if checkpoint else "")
    except (ValueError, OSError, ImportError) as err:
        _fail(str(err))


@map_group.command("describe")
@click.argument("map_dir", type=click.Path(path_type=Path))
@_backend_options
def map_describe(map_dir: Path, backend: str, checkpoint: Path | None) -> None:
    """Compute and store a descriptor for every view of a map (replacing any earlier ones)."""
    from egonav.topomap import save_descriptors
    from egonav.vpr.matching import describe_map

    try:
        topomap = load_topomap(map_dir)
    except MapFormatError as err:
        _fail(str(err))
    model = _make_backend(backend, checkpoint)
    descriptors = describe_map(topomap, model)
    save_descriptors(map_dir, descriptors)
    click.echo(f"stored {len(topomap.views)} descriptors ({descriptors.backend}, {descriptors.dim}-d) in {map_dir}")


@main.group("vpr")
def vpr_group() -> None:
    """Place-recognition descriptors outside the agent."""


@vpr_group.command("embed")
@_backend_options
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output .npy file: an N×D float32 array, rows in the order of the images.")
@click.argument("images", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path))
def vpr_embed(backend: str, checkpoint: Path | None, out_file: Path, images: tuple[Path, ...]) -> None:
    """Write the descriptors of IMAGE... to an .npy file."""
    from egonav.topomap.io import read_rgb

    model = _make_backend(backend, checkpoint)
    try:
        vectors = model.describe([read_rgb(p) for p in images])
    except ValueError as err:
        _fail(str(err))
    out_file.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_file.with_name(f".{out_file.name}.tmp")
    with open(tmp, "wb") as f:
        np.save(f, vectors.astype(np.float32), allow_pickle=False)
    tmp.replace(out_file)
    click.echo(f"wrote {out_file}: {vectors.shape[0]}×{vectors.shape[1]} ({model.name})")


@main.command("segment")
@click.option("--backend", type=click.Choice(["ground-plane", "dformerv2", "onnx"]), default="ground-plane",
              show_default=True)
@click.option("--checkpoint", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="dformerv2: the official .pth or an `egonav export dformerv2` .onnx; onnx: the model.")
@click.option("--traversable-classes", default="", help="Comma-separated traversable class ids (onnx: required; "
              "dformerv2: default 1,19 = floor, floor mat).")
@click.option("--input-size", default="240x320", show_default=True,
              help="HxW the dformerv2 checkpoint runs at in torch (ONNX exports have their own).")
@click.option("--rgb", "rgb_path", required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("--depth", "depth_path", required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="Depth as .npy (metres) or 16-bit PNG (millimetres).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--hfov", type=float, default=90.0, show_default=True, help="Horizontal field of view (deg).")
@click.option("--camera-height", type=float, default=0.88, show_default=True, help="Camera height above the floor (m).")
@click.option("--pitch", type=float, default=20.0, show_default=True, help="Camera pitch below the horizon (deg).")
def segment(backend: str, checkpoint: Path | None, traversable_classes: str, input_size: str, rgb_path: Path,
            depth_path: Path, out_dir: Path, hfov: float, camera_height: float, pitch: float) -> None:
    """Segment one RGB-D frame: traversable mask and confidence (and the class map) as PNG and NPY."""
    from PIL import Image

    from egonav.geometry import CameraMount, PinholeCamera
    from egonav.topomap.io import read_depth, read_rgb

    try:
        rgb, depth = read_rgb(rgb_path), read_depth(depth_path)
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"depth is {depth.shape[1]}×{depth.shape[0]}, the image {rgb.shape[1]}×{rgb.shape[0]}")
        if backend == "ground-plane":
            from egonav.perception.ground_plane import GroundPlaneSegmenter

            camera = PinholeCamera.from_fov(rgb.shape[1], rgb.shape[0], hfov)
            segmenter = GroundPlaneSegmenter(camera, CameraMount(height_m=camera_height, pitch_down_deg=pitch))
        elif backend == "dformerv2":
            if checkpoint is None:
                raise ValueError("the dformerv2 backend needs --checkpoint (official .pth or exported .onnx)")
            from egonav.perception.dformerv2_segmenter import TRAVERSABLE_CLASSES, DFormerV2Segmenter

            classes = [int(c) for c in _csv(traversable_classes)] or list(TRAVERSABLE_CLASSES)
            segmenter = DFormerV2Segmenter.from_file(checkpoint, _size_hw(input_size), classes)
        else:
            if checkpoint is None or not traversable_classes:
                raise ValueError("the onnx backend needs --checkpoint MODEL.onnx and --traversable-classes")
            from egonav.perception.onnx_segmenter import OnnxSegmenter

            segmenter = OnnxSegmenter(checkpoint, [int(c) for c in _csv(traversable_classes)])
        result = segmenter.segment(rgb, depth)
    except ValueError as err:
        _fail(str(err))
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


@main.group("dataset")
def dataset_group() -> None:
    """Training data from the simulator."""


@dataset_group.command("export")
@click.option("--scenes", type=click.IntRange(min=1), required=True, help="Number of scenes (families in turn).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--per-scene", type=click.IntRange(min=1), default=2, show_default=True, help="Trajectories per scene.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Varies the drives.")
@click.option("--held-out", is_flag=True, help="Use the held-out evaluation scenes (seeds 5000 on) instead of the training scenes (1000 on).")
@click.option("--swerving", is_flag=True,
              help="Drive by pure pursuit with frequent swerves that are steered back (far more turning frames).")
def dataset_export(scenes: int, out_dir: Path, per_scene: int, seed: int, held_out: bool, swerving: bool) -> None:
    """Drive the simulator and write trajectories in the GNM/ViNT training layout (resumable)."""
    from tqdm import tqdm

    from egonav.sim.dataset import export_dataset

    bar = tqdm(total=scenes * per_scene, unit="trajectory")
    folders = export_dataset(out_dir, scenes, trajectories_per_scene=per_scene, seed=seed,
                             held_out=held_out, swerving=swerving,
                             progress=lambda message: (bar.update(1), bar.set_postfix_str(message)))
    bar.close()
    click.echo(f"{len(folders)} trajectories in {out_dir} (see {out_dir / 'dataset.yaml'})")


@main.group("train")
def train_group() -> None:
    """Train learned models (torch; CPU or GPU)."""


@train_group.command("gnm")
@click.option("--data", "data_dir", required=True, type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="A folder written by `egonav dataset export` (or the official layout with a dataset.yaml).")
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Checkpoint; training resumes from it when it exists.")
@click.option("--epochs", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=64, show_default=True)
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda, cuda:0, …")
@click.option("--lr", type=click.FloatRange(min=0.0, min_open=True), default=7e-4, show_default=True,
              help="Adam learning rate (the official 7e-4); also applied when resuming, for a step decay.")
@click.option("--official-start", is_flag=True,
              help="Default initialisation of the heads and the full rate from the first step (the official "
                   "start) instead of heads at the label means and a 300-step warm-up.")
def train_gnm_command(data_dir: Path, out_file: Path, epochs: int, batch: int, device: str, lr: float,
                      official_start: bool) -> None:
    """Train GNM with the official losses and goal sampling."""
    from egonav.prediction.training import OFFICIAL_START, TrainConfig, train_gnm

    config = TrainConfig(epochs=epochs, batch=batch, device=device, lr=lr, **(OFFICIAL_START if official_start else {}))
    try:
        train_gnm(data_dir, out_file, config, log=click.echo)
    except ValueError as err:
        _fail(str(err))


@main.group("evaluate")
def evaluate_group() -> None:
    """Evaluate learned models on held-out simulator data."""


@evaluate_group.command("predictors")
@click.option("--data", "data_dir", required=True, type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="Held-out drives (`egonav dataset export --held-out`).")
@click.option("--checkpoint", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
              help="A GNM: gnm-sim safetensors or a training checkpoint (default: the shipped gnm-sim).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seeds the goal distances.")
def evaluate_predictors_cmd(data_dir: Path, checkpoint: Path | None, seed: int) -> None:
    """Waypoint error and distance-head accuracy of a GNM beside straight-ahead and map-pose predictors."""
    from egonav.prediction.evaluation import format_table, run_evaluation
    from egonav.prediction.gnm_sim import load_gnm_sim

    try:
        if checkpoint is None or checkpoint.suffix == ".safetensors":
            model, meta = load_gnm_sim(checkpoint)
            spacing, name = float(meta["metric_waypoint_spacing"]), "gnm-sim" if checkpoint is None else checkpoint.name
        else:
            import torch

            from egonav.prediction.gnm import load_gnm

            model, name = load_gnm(checkpoint), checkpoint.name
            spacing = float(torch.load(checkpoint, map_location="cpu", weights_only=True)["metric_waypoint_spacing"])
        rows = run_evaluation(data_dir, model, name, spacing, spacing, seed)
    except (ValueError, KeyError) as err:
        _fail(str(err))
    click.echo(format_table(rows))


@main.group("export")
def export_group() -> None:
    """Export learned models to ONNX."""


@export_group.command("gnm")
@click.option("--checkpoint", required=True,
              help="GNM checkpoint: the official .pth or a state_dict, a gnm-sim .safetensors file, or "
                   "'gnm-sim' for the shipped weights.")
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path))
def export_gnm(checkpoint: str, out_file: Path) -> None:
    """Write a GNM checkpoint as ONNX and check it against torch (gnm-sim weights record their metres
    per unit in the ONNX metadata)."""
    from egonav.checkpoints import CheckpointError
    from egonav.prediction.gnm import load_gnm, torch_runner
    from egonav.prediction.gnm_sim import load_gnm_sim
    from egonav.prediction.onnx_gnm import export_gnm_onnx, onnx_runner

    metres_per_unit = None
    try:
        if checkpoint == "gnm-sim" or checkpoint.endswith(".safetensors"):
            model, meta = load_gnm_sim(None if checkpoint == "gnm-sim" else checkpoint)
            metres_per_unit = float(meta["metric_waypoint_spacing"])
        elif not Path(checkpoint).is_file():
            _fail(f"{checkpoint}: no such checkpoint file")
        else:
            model = load_gnm(checkpoint)
    except CheckpointError as err:
        _fail(str(err))
    export_gnm_onnx(model, out_file, metres_per_unit=metres_per_unit)
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((1, 18, 64, 85)).astype(np.float32)
    goal = rng.standard_normal((1, 3, 64, 85)).astype(np.float32)
    reference, exported = torch_runner(model)(obs, goal), onnx_runner(out_file)(obs, goal)
    gap = max(float(np.abs(a - b).max()) for a, b in zip(reference, exported))
    click.echo(f"wrote {out_file}; onnxruntime vs torch on a random input: max |difference| {gap:.2e}")


@export_group.command("dformerv2")
@click.option("--checkpoint", required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="An official DFormerv2 checkpoint (.pth).")
@click.option("--input-size", default="240x320", show_default=True, help="HxW the exported model runs at.")
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path))
def export_dformerv2(checkpoint: Path, input_size: str, out_file: Path) -> None:
    """Write a DFormerv2 checkpoint as ONNX for one input size (fixed NMF bases), checked against torch."""
    import torch

    from egonav.checkpoints import CheckpointError
    from egonav.perception.dformerv2 import export_dformerv2_onnx, load_dformerv2
    from egonav.perception.dformerv2_segmenter import onnx_logits_runner

    height, width = _size_hw(input_size)
    try:
        model = load_dformerv2(checkpoint)
        export_dformerv2_onnx(model, out_file, height, width)
    except (CheckpointError, ValueError) as err:
        _fail(str(err))
    rng = np.random.default_rng(0)
    rgb, depth = (rng.standard_normal((1, 3, height, width)).astype(np.float32) for _ in range(2))
    with torch.no_grad():
        reference = model.lowres_logits(torch.from_numpy(rgb), torch.from_numpy(depth)).numpy()
    exported = onnx_logits_runner(out_file)[0](rgb, depth)
    agree = float((reference.argmax(1) == exported.argmax(1)).mean())
    click.echo(f"wrote {out_file} (DFormerv2-{model.variant} {model.dataset}, {height}×{width}); onnxruntime vs "
               f"torch on a random input: max |Δlogit| {np.abs(reference - exported).max():.2e}, argmax agreement {agree:.1%}")


@export_group.command("gnm-sim")
@click.option("--checkpoint", required=True, type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A checkpoint written by `egonav train gnm`.")
@click.option("--data", "data_dir", required=True, type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="The dataset it was trained on (its dataset.yaml is recorded in the metadata).")
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path))
def export_gnm_sim(checkpoint: Path, data_dir: Path, out_file: Path) -> None:
    """Write a trained GNM as float16 safetensors with its training facts (the shipped gnm-sim format)."""
    import yaml

    from egonav.checkpoints import CheckpointError
    from egonav.prediction.gnm_sim import write_gnm_sim

    info = yaml.safe_load((data_dir / "dataset.yaml").read_text())
    try:
        path = write_gnm_sim(checkpoint, out_file, info)
    except CheckpointError as err:
        _fail(str(err))
    click.echo(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


def _size_hw(value: str) -> tuple[int, int]:
    try:
        height, width = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected HxW such as 240x320, got {value!r}") from None
    return height, width


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


@main.command("bench")
@click.option("--presets", default="placenav,placenav-falco,egonav", show_default=True, help="Comma-separated presets.")
@click.option("--levels", default="short,medium,long", show_default=True, help="Comma-separated distance levels.")
@click.option("--episodes", type=click.IntRange(min=1), default=30, show_default=True,
              help="Episodes per level: the first N seeds of the list.")
@click.option("--seeds", default=None, help="Comma-separated episode seeds (default: the published list 0..29).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--resume", is_flag=True, help="Skip the episodes already in OUT/results.jsonl.")
@click.option("--dynamic", is_flag=True, help="Two people cross the route.")
@click.option("--lighting-shift", is_flag=True, help="Navigate under the shifted lighting (maps keep the default).")
@click.option("--predictor", default="default", show_default=True,
              help="default (the configuration's) | map-poses | gnm-sim | gnm:PATH | gnm-onnx:PATH")
@click.option("--success-radius", type=float, default=1.0, show_default=True, help="Success radius (m).")
def bench(presets: str, levels: str, episodes: int, seeds: str | None, workers: int, out_dir: Path, resume: bool,
          dynamic: bool, lighting_shift: bool, predictor: str, success_radius: float) -> None:
    """Run presets on simulator episodes; one JSON line per episode in OUT/results.jsonl, then the tables."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import EpisodeSpec, RunOptions, read_results, run_benchmark
    from egonav.sim.episodes import LEVELS, PUBLISHED_SEEDS

    preset_list, level_list = _csv(presets), _csv(levels)
    for p in preset_list:
        if p not in PRESETS:
            _fail(f"unknown preset {p!r}; allowed: {', '.join(PRESETS)}")
    for lv in level_list:
        if lv not in LEVELS:
            _fail(f"unknown level {lv!r}; allowed: {', '.join(LEVELS)}")
    try:
        seed_list = [int(x) for x in _csv(seeds)] if seeds else None
    except ValueError:
        _fail(f"--seeds must be comma-separated integers, got {seeds!r}")
    specs = [EpisodeSpec(p, lv, sd) for p in preset_list for lv in level_list
             for sd in (seed_list or list(PUBLISHED_SEEDS[lv]))[:episodes]]
    options = RunOptions(predictor=predictor, success_radius_m=success_radius, dynamic=dynamic,
                         lighting_shift=lighting_shift, cache_dir=str(out_dir / "cache"))
    try:
        run_benchmark(specs, options, out_dir / "results.jsonl", workers=workers, resume=resume)
    except FileExistsError as err:
        _fail(str(err))
    click.echo(write_reports(read_results(out_dir / "results.jsonl"), out_dir))


@main.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--plots/--no-plots", default=True, show_default=True, help="Top-down trajectory plot per episode.")
def report(run_dir: Path, plots: bool) -> None:
    """Regenerate the tables (and trajectory plots) of a benchmark run from its JSON lines."""
    from egonav.bench.report import write_reports
    from egonav.bench.runner import read_results

    records = read_results(run_dir / "results.jsonl")
    if not records:
        _fail(f"{run_dir / 'results.jsonl'} holds no results")
    click.echo(write_reports(records, run_dir))
    if plots:
        from egonav.bench.plots import save_episode_plots

        count = save_episode_plots(records, run_dir)
        click.echo(f"wrote {count} trajectory plots to {run_dir / 'plots'}")


@main.command("demo")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("demo-output"),
              show_default=True)
@click.option("--preset", "preset_name", type=click.Choice(list(PRESETS)), default="egonav", show_default=True)
@click.option("--predictor", default="gnm-sim", show_default=True,
              help="gnm-sim (shipped, needs torch) | map-poses (weight-free) | gnm:PATH | gnm-onnx:PATH")
def demo(out_dir: Path, preset_name: str, predictor: str) -> None:
    """The main job: build a scene, collect its map, run one medium episode, print SR/SPL and latency, plot."""
    from egonav.bench.demo import run_demo

    try:
        run_demo(out_dir, preset_name, echo=click.echo, predictor=predictor)
    except ImportError as err:
        _fail(f"{err}: the {predictor} predictor needs the torch extra (pip install -e '.[torch]'); "
              "--predictor map-poses runs without it")


@main.group("config")
def config_group() -> None:
    """Show configurations and presets."""


@config_group.command("show")
@click.option("--preset", "preset_name", type=click.Choice(list(PRESETS)), default=None,
              help="Show this preset (default: the full egonav configuration).")
@click.option("--config", "config_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A YAML file to load and validate (its 'preset' key picks the base).")
def config_show(preset_name: str | None, config_file: Path | None) -> None:
    """Print the effective configuration as YAML, with each value's meaning and source."""
    try:
        if config_file is not None:
            config = load_config(config_file)
        else:
            config = preset(preset_name or "egonav")
    except ConfigError as err:
        _fail(str(err))
    missing = missing_stages(config)
    if missing:
        click.echo("# not implemented yet in this egonav, needed by this configuration: " + "; ".join(missing))
    click.echo(dump_config(config), nl=False)


@config_group.command("presets")
def config_presets() -> None:
    """List the presets and what each changes from the full egonav configuration."""
    for name, overrides in PRESETS.items():
        changes = ", ".join(f"{k}={v}" for k, v in overrides.items()) or "(the full system)"
        click.echo(f"{name:16s} {changes}")


@main.group("sim")
def sim_group() -> None:
    """The embedded simulator: layout families and previews."""


@sim_group.command("families")
def sim_families() -> None:
    """List the procedural layout families."""
    from egonav.sim.layouts import FAMILY_DESCRIPTIONS

    for name, text in FAMILY_DESCRIPTIONS.items():
        click.echo(f"{name:10s} {text}")


def _family_option(f):
    from egonav.sim.layouts import FAMILIES

    return click.option("--family", required=True, type=click.Choice(list(FAMILIES)), help="Layout family.")(f)


@sim_group.command("preview")
@_family_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--views", type=click.IntRange(min=0, max=20), default=3, show_default=True,
              help="Camera views along the tour.")
def sim_preview(family: str, seed: int, out_dir: Path, views: int) -> None:
    """Write a top-down PNG (boxes, free space, tour, map nodes) and camera views (RGB, depth, labels)."""
    from PIL import Image

    from egonav.sim.collect import CollectionConfig, collect_map, tour_path, tour_poses
    from egonav.sim.freespace import FreeSpace
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import MujocoRenderer
    from egonav.sim.robot import RobotConfig
    from egonav.viz.topdown import depth_image, label_image, save_topdown

    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig()
    scene = generate_scene(family, seed)
    free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
    renderer = MujocoRenderer(scene, robot)
    config = CollectionConfig()
    tour = tour_path(scene, free, np.random.default_rng(config.seed))
    topomap = collect_map(scene, robot, config, renderer=renderer)
    save_topdown(out_dir / "topdown.png", scene, free, tour=tour, topomap=topomap)
    poses = tour_poses(tour, config)
    for k, i in enumerate(np.linspace(0, len(poses) - 1, views + 2)[1:-1].astype(int)):
        view = renderer.render(poses[i])
        Image.fromarray(view.rgb).save(out_dir / f"view{k}_rgb.png")
        Image.fromarray(depth_image(view.depth, robot.max_depth_m)).save(out_dir / f"view{k}_depth.png")
        Image.fromarray(label_image(view.labels)).save(out_dir / f"view{k}_labels.png")
    click.echo(f"wrote {out_dir}: topdown.png and {views} views; {len(scene.boxes)} boxes, "
               f"{topomap.num_nodes} map nodes")


@map_group.command("collect")
@_family_option
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--lighting", type=click.Choice(["default", "shifted"]), default="default", show_default=True)
@click.option("--pose-noise", type=float, default=0.0, show_default=True, help="Position noise std (m).")
def map_collect(family: str, seed: int, out_dir: Path, lighting: str, pose_noise: float) -> None:
    """Drive the mapping tour in a simulator scene and write the map."""
    from egonav.sim.collect import CollectionConfig, collect_map
    from egonav.sim.layouts import generate_scene
    from egonav.sim.render import Lighting

    try:
        config = CollectionConfig(pose_noise_m=pose_noise)
    except ConfigError as err:
        _fail(str(err))
    light = Lighting.shifted() if lighting == "shifted" else Lighting()
    topomap = collect_map(generate_scene(family, seed), config=config, lighting=light)
    save_topomap(topomap, out_dir)
    click.echo(f"wrote {out_dir}: {topomap.num_nodes} nodes, {len(topomap.views)} views, {topomap.num_edges} edges")


if __name__ == "__main__":
    main()
