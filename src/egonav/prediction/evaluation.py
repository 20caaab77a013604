"""Waypoint-predictor evaluation on held-out simulator drives against the geometric ground truth.

Samples: in every trajectory of a dataset written by ``egonav dataset export --held-out``, every 2nd frame
with a full context, and a goal d frames ahead with d uniform in 1 … 20 (seeded). The ground truth of a
sample is the drive itself: the robot's next positions in its own frame (x forward, y left, metres).

Metrics (waypoint index 2, the one the agent uses, on samples with 2 < d < 10, where GNM is trained to
act): the error |ŵ − w| in metres; the direction error |∠ŵ − ∠w| in degrees, over the samples where the
robot moves (|w| ≥ 0.1 m: on-the-spot turns have no direction) and over the turning ones among them
(|∠w| > 15°); the spread (standard deviation) of the lateral coordinate ŷ beside that of the true y,
which shows at a glance whether a predictor steers at all; the distance head's mean absolute error (frames) and the fraction
within ±2 frames of d, over all samples.

Predictors compared (with the ground truth itself as the last row): a GNM (the shipped ``gnm-sim`` or any checkpoint); *straight ahead* (waypoints on
the x axis at the training data's mean step; distance = the mean of d, 10.5); *map poses* (the weight-free
default) given the true poses: ŵ points at the goal frame's recorded position, scaled to the true
waypoint's range (which favours it: it has no notion of range) and has no distance head.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egonav.prediction.training import MAX_ACTION_DIST, MAX_DIST, MIN_ACTION_DIST, TrajectoryDataset

__all__ = ["EvaluationRow", "NetworkUnderTest", "Sample", "evaluate_predictors", "evaluation_samples", "format_table", "ground_truth",
           "run_evaluation"]

WAYPOINT_INDEX = 2
TURN_DEG = 15.0
MIN_MOVE_M = 0.1
SAMPLE_EVERY = 2

# samples → (predicted distances (N,) in frames, or None without a distance head;
#             waypoints (N, 5, 2) in metres, robot frame)
BatchPredictor = Callable[[list["Sample"]], tuple[np.ndarray | None, np.ndarray]]


@dataclass(frozen=True)
class Sample:
    trajectory: int
    frame: int
    distance: int


@dataclass(frozen=True)
class EvaluationRow:
    name: str
    n_action: int
    waypoint_error_m: float
    waypoint_error_median_m: float
    direction_error_deg: float
    n_turning: int
    turning_direction_error_deg: float
    lateral_spread_m: float
    distance_mae: float | None
    distance_within_2: float | None


def evaluation_samples(data: TrajectoryDataset, seed: int = 0) -> list[Sample]:
    rng = np.random.default_rng(seed)
    samples = []
    for t, (_, pos, _) in enumerate(data.trajectories):
        for i in range(data.context_size, len(pos) - MAX_DIST - 1, SAMPLE_EVERY):
            samples.append(Sample(t, i, int(rng.integers(1, MAX_DIST + 1))))
    if not samples:
        raise ValueError("the dataset's trajectories are too short for evaluation samples")
    return samples


def _angle_deg(xy: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(xy[..., 1], xy[..., 0]))


def _angle_gap_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


def evaluate_predictors(data: TrajectoryDataset, predictors: dict[str, BatchPredictor],
                        samples: list[Sample]) -> list[EvaluationRow]:
    """One row per predictor over the same samples."""
    truth = np.stack([data.labels(s.trajectory, s.frame)[:, :2] for s in samples]) * data.spacing
    d = np.array([s.distance for s in samples], dtype=float)
    acting = (d > MIN_ACTION_DIST) & (d < MAX_ACTION_DIST)
    w = truth[acting, WAYPOINT_INDEX]
    moving = np.linalg.norm(w, axis=1) >= MIN_MOVE_M
    turning = moving & (np.abs(_angle_deg(w)) > TURN_DEG)
    rows = []
    for name, predict in predictors.items():
        dist, waypoints = predict(samples)
        p = waypoints[acting, WAYPOINT_INDEX]
        err = np.linalg.norm(p - w, axis=1)
        gap = _angle_gap_deg(_angle_deg(p), _angle_deg(w))
        rows.append(EvaluationRow(
            name, int(acting.sum()), float(err.mean()), float(np.median(err)), float(gap[moving].mean()),
            int(turning.sum()), float(gap[turning].mean()) if turning.any() else float("nan"), float(p[:, 1].std()),
            None if dist is None else float(np.abs(dist - d).mean()),
            None if dist is None else float((np.abs(dist - d) <= 2).mean())))
    return rows


def straight_ahead(step_m: float) -> BatchPredictor:
    def predict(samples: list[Sample]):
        ahead = np.column_stack([np.arange(1, 6) * step_m, np.zeros(5)])
        return np.full(len(samples), (1 + MAX_DIST) / 2.0), np.repeat(ahead[None], len(samples), axis=0)
    return predict


def ground_truth(data: TrajectoryDataset) -> BatchPredictor:
    """The drive's own future positions: zero error; its row shows the true lateral spread."""
    def predict(samples: list[Sample]):
        return None, np.stack([data.labels(s.trajectory, s.frame)[:, :2] for s in samples]) * data.spacing
    return predict


def map_poses_true_poses(data: TrajectoryDataset) -> BatchPredictor:
    def predict(samples: list[Sample]):
        out = np.zeros((len(samples), 5, 2))
        for n, s in enumerate(samples):
            goal_xy = data.trajectories[s.trajectory][1][s.frame + s.distance]
            local = data.robot_frame(s.trajectory, s.frame, goal_xy)
            unit = local / (np.linalg.norm(local) + 1e-9)
            ranges = np.linalg.norm(data.labels(s.trajectory, s.frame)[:, :2], axis=1) * data.spacing
            out[n] = ranges[:, None] * unit[None]
        return None, out
    return predict


def _batched(data: TrajectoryDataset, run, batch: int) -> BatchPredictor:
    """A BatchPredictor from ``run(obs, goals)`` → (distances (B,), waypoints (B, L, 2) in metres) on the
    dataset's cached frames (context: ``data.context_size`` frames before the current one)."""
    from egonav.prediction.gnm import normalise_frames

    def predict(samples: list[Sample]):
        dists, ways = [], []
        for start in range(0, len(samples), batch):
            obs, goals = [], []
            for s in samples[start:start + batch]:
                frames = data.trajectories[s.trajectory][0]
                obs.append(normalise_frames(list(frames[s.frame - data.context_size:s.frame + 1]))[0])
                goals.append(normalise_frames([frames[s.frame + s.distance]])[0])
            dist, waypoints = run(np.stack(obs), np.stack(goals))
            dists.append(dist)
            ways.append(waypoints)
        return np.concatenate(dists), np.concatenate(ways)

    return predict


def gnm_batch_predictor(model, metres_per_unit: float, data: TrajectoryDataset, batch: int = 64) -> BatchPredictor:
    """Batched inference (torch, no grad) of a GNM or a ViNT (the same inputs and outputs) on the dataset's frames."""
    import torch

    def run(obs: np.ndarray, goals: np.ndarray):
        with torch.no_grad():
            dist, actions = model(torch.from_numpy(obs), torch.from_numpy(goals))
        return dist.numpy().ravel(), actions.numpy()[:, :, :2] * metres_per_unit

    return _batched(data, run, batch)


def nomad_batch_predictor(model, metres_per_unit: float, data: TrajectoryDataset, seed: int = 0,
                          batch: int = 64) -> BatchPredictor:
    """Batched NoMaD in navigation mode (torch): one DDPM sample per evaluation sample (the deployment draws 8
    and takes the first: the same distribution), seeded; the distance head on the same conditioning."""
    from egonav.prediction.nomad import (
        TRAJECTORY_LENGTH,
        actions_from_deltas,
        ddpm_schedule,
        sample_actions,
        torch_parts,
    )

    parts, schedule, rng = torch_parts(model), ddpm_schedule(), np.random.default_rng(seed)

    def run(obs: np.ndarray, goals: np.ndarray):
        cond = parts.encode(obs, goals, np.zeros(len(obs), dtype=np.int64))
        initial = rng.standard_normal((len(obs), TRAJECTORY_LENGTH, 2), dtype=np.float32)
        deltas = sample_actions(lambda x, t: parts.predict_noise(x, np.full(len(obs), t), cond), initial, schedule,
                                rng=rng)
        return parts.distance(cond).ravel(), actions_from_deltas(deltas) * metres_per_unit

    return _batched(data, run, batch)


@dataclass(frozen=True)
class NetworkUnderTest:
    """A learned predictor for :func:`run_evaluation`: its row name, kind (gnm, vint or nomad), the torch model and
    its metres per output unit."""

    name: str
    kind: str
    model: object
    metres_per_unit: float


def run_evaluation(data_dir: Path, networks: list[NetworkUnderTest], step_m: float, seed: int = 0) -> list[EvaluationRow]:
    """The standard comparison: each network, straight ahead at ``step_m`` per frame, map poses with true poses,
    the ground truth. NoMaD reads the frames at its own size (96×96) and context (3), on the same samples."""
    from egonav.prediction.nomad import NOMAD_IMAGE_SIZE, TRAJECTORY_LENGTH

    data = TrajectoryDataset(data_dir, seed=seed)
    samples = evaluation_samples(data, seed)
    predictors: dict[str, BatchPredictor] = {}
    for net in networks:
        if net.metres_per_unit is None:
            raise ValueError(f"{net.name}: records no metric waypoint spacing (give a -sim file or an egonav "
                             "training checkpoint)")
        if net.kind == "nomad":
            frames = TrajectoryDataset(data_dir, net.model.vision_encoder.context_size, TRAJECTORY_LENGTH,
                                       image_size=NOMAD_IMAGE_SIZE, learn_angle=False)
            predictors[net.name] = nomad_batch_predictor(net.model, net.metres_per_unit, frames, seed)
        else:
            predictors[net.name] = gnm_batch_predictor(net.model, net.metres_per_unit, data)
    predictors |= {"straight ahead": straight_ahead(step_m),
                   "map poses (true poses, range given)": map_poses_true_poses(data),
                   "ground truth": ground_truth(data)}
    return evaluate_predictors(data, predictors, samples)


def format_table(rows: list[EvaluationRow]) -> str:
    lines = ["| predictor | waypoint error m (mean / median) | direction error ° | turning: direction error ° | "
             "lateral spread m | distance MAE (frames) | distance within ±2 |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        dist = "—" if r.distance_mae is None else f"{r.distance_mae:.2f}"
        within = "—" if r.distance_within_2 is None else f"{100 * r.distance_within_2:.0f} %"
        lines.append(f"| {r.name} | {r.waypoint_error_m:.3f} / {r.waypoint_error_median_m:.3f} (n={r.n_action}) | "
                     f"{r.direction_error_deg:.1f} | {r.turning_direction_error_deg:.1f} (n={r.n_turning}) | "
                     f"{r.lateral_spread_m:.3f} | {dist} | {within} |")
    return "\n".join(lines)
