"""The options that ``egonav bench`` and ``egonav sweep`` share: which episodes, under which conditions, run where."""

from __future__ import annotations

import functools
from collections.abc import Callable

import click

from egonav.cli._common import csv_list, path_option

__all__ = ["PREDICTOR_HELP", "VPR_HELP", "condition_options", "episode_options", "execution_options", "seed_list"]

PREDICTOR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a predictor of "
                  "egonav.prediction.PREDICTORS (map-poses, gnm-sim, gnm:PATH, gnm-onnx:PATH, vint:PATH, nomad:PATH, …)")
VPR_HELP = ("default (the configuration's) | NAME | NAME:CHECKPOINT, NAME a descriptor backend of "
            "egonav.vpr.DESCRIPTORS (hog, thumbnail, vpr-sim, mixvpr:PATH, …)")


def condition_options(f: Callable) -> Callable:
    """The conditions of the episodes (people, lighting, camera, odometry, scene set, predictor, descriptors,
    map source, success radius, oracle), handed to the command as one ``options`` (:class:`RunOptions`)."""

    @functools.wraps(f)
    def command(*, dynamic: bool, people: int | None, lighting_shift: bool, camera_effects: bool, odometry_noise: str,
                scenes: str, predictor: str, vpr: str, map_source: str, success_radius: float, oracle: str | None,
                **kwargs):
        from egonav.bench.runner import RunOptions
        from egonav.sim.episodes import DYNAMIC_PEOPLE

        if dynamic and people not in (None, DYNAMIC_PEOPLE):
            raise click.UsageError(f"--dynamic is --people {DYNAMIC_PEOPLE}; got --people {people} as well")
        options = RunOptions(predictor=predictor, vpr=vpr, success_radius_m=success_radius,
                             people=DYNAMIC_PEOPLE if dynamic else people or 0, lighting_shift=lighting_shift,
                             camera_effects=camera_effects, oracle=oracle, odometry_noise=_odometry_noise(odometry_noise),
                             scenes=scenes, map_source=map_source)
        return f(options=options, **kwargs)

    for option in reversed((
        click.option("--dynamic", is_flag=True, help="Two people cross the route (the same as --people 2)."),
        click.option("--people", type=click.IntRange(min=0), default=None,
                     help="People crossing the route in every episode (0, 2, 4, 8, …; social-force walkers)."),
        click.option("--lighting-shift", is_flag=True, help="Navigate under the shifted lighting (maps keep the default)."),
        click.option("--camera-effects", is_flag=True,
                     help="Add a real RGB-D camera's exposure drift, noise, motion blur, depth noise and edge holes."),
        click.option("--odometry-noise", default="1", show_default=True,
                     help="Wheel odometry in every observation, its errors times this (0: perfect; off: no odometry)."),
        click.option("--scenes", type=click.Choice(["eval", "tuning"]), default="eval", show_default=True,
                     help="Episodes in the twelve evaluation scenes, or in the five held-out scenes to tune parameters on."),
        click.option("--predictor", default="default", show_default=True, help=PREDICTOR_HELP),
        click.option("--vpr", default="default", show_default=True, help=VPR_HELP),
        click.option("--map-source", type=click.Choice(["collected", "ros1", "sqlite3", "mcap"]), default="collected",
                     show_default=True, help="Build each scene's map from its tour directly, or from the tour recorded "
                                             "as a ROS bag of that storage (docs/robot.md)."),
        click.option("--success-radius", type=float, default=1.0, show_default=True, help="Success radius (m)."),
        click.option("--oracle", type=click.Choice(["localization", "waypoint"]), default=None,
                     help="Diagnostic only: ground truth in place of the localization (start node, nearest node of Γ, "
                          "true heading, no recovery) or of the predictor (1 m ahead on the geodesic to the subgoal); "
                          "recorded per episode."),
    )):
        command = option(command)
    return command


def execution_options(f: Callable) -> Callable:
    """Where the episodes run and where their results go: ``--out`` and ``--resume`` as they are, and the
    ``--executor`` (with ``--workers``, ``--threads``, ``--address``) handed to the command as one ``executor``
    beside ``threads``."""

    @functools.wraps(f)
    def command(*, executor: str, address: str | None, workers: int, threads: int, **kwargs):
        from egonav.bench.executors import make_executor

        return f(executor=make_executor(executor, workers=workers, threads=threads, address=address), threads=threads,
                 **kwargs)

    for option in reversed((
        click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
                     help="Run the episodes in processes of this machine, or on a Ray cluster (pip install "
                          "'egonav[ray]'); the results file is written here either way."),
        click.option("--address", default=None,
                     help="The Ray cluster to join (auto: the one this machine belongs to; default: a local one)."),
        click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
                     help="Worker processes (local) or actors (Ray)."),
        click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
                     help="Inference threads per worker (torch and onnxruntime); workers × threads should not exceed "
                          "the cores."),
        path_option("--out", "out_dir", required=True, file_okay=False),
        click.option("--resume", is_flag=True, help="Skip the episodes already in OUT/results.jsonl (lost ones run again)."),
    )):
        command = option(command)
    return command


def episode_options(f: Callable) -> Callable:
    """``--levels``, ``--episodes`` and ``--seeds``: which episodes each configuration runs."""
    f = click.option("--seeds", default=None, help="Comma-separated episode seeds (default: the published list 0..29).")(f)
    f = click.option("--episodes", type=click.IntRange(min=1), default=30, show_default=True,
                     help="Episodes per level: the first N seeds of the list.")(f)
    return click.option("--levels", default="short,medium,long", show_default=True,
                        help="Comma-separated distance levels.")(f)


def seed_list(seeds: str | None) -> list[int] | None:
    """``--seeds`` '3, 7' → [3, 7]; None when not given."""
    return [_integer(s, "--seeds") for s in csv_list(seeds)] or None


def _odometry_noise(value: str) -> float | None:
    if value.strip().lower() == "off":
        return None
    try:
        return float(value)
    except ValueError:
        raise click.BadParameter(f"expected a number ≥ 0 or 'off', got {value!r}", param_hint="--odometry-noise") from None


def _integer(value: str, option: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {value!r}", param_hint=option) from None


