"""Training data for waypoint predictors: simulator drives in the layout GNM/ViNT training code reads.

Each trajectory is a folder ``<scene>_<k>/`` of numbered frames ``0.jpg, 1.jpg, …`` (160×120 RGB, 4 Hz,
the official training rate) and ``traj_data.pkl``, a pickled dict with ``position`` (T, 2) and ``yaw``
(T,) float64 world poses (m, rad). A drive follows a scene's tour the way a teleoperated robot drives
it, with realistic variation: the speed changes every few seconds (0.2–0.6 m/s), the robot wanders up to
0.3 m off the centre line, every 8–20 s it veers up to 0.7 m off the route and recovers, it turns on the
spot where the tour reverses, and the lighting is the default or the shifted one. The ``swerving`` style
drives a unicycle by pure pursuit that swerves every 1.5–4 s and steers back (far more turning frames).
No drive ever slides sideways or jumps.
Scenes use seeds from 1000 on, disjoint from the benchmark's evaluation (0–3) and tuning (100) scenes
and from the predictor evaluation's held-out scenes (``HELDOUT_SEED_BASE``, 5000 on). ``dataset.yaml``
records the metric waypoint spacing (mean distance between frames) that the official data configuration
asks for.

A trajectory is written into a temporary folder and renamed when complete, so an interrupted export
resumes where it stopped and never leaves a partial trajectory.
"""

from __future__ import annotations

import pickle
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from PIL import Image
from scipy import ndimage

from egonav.files import atomic_write
from egonav.geometry import wrap_angle
from egonav.sim.collect import resample_path, tour_path
from egonav.sim.freespace import FreeSpace
from egonav.sim.layouts import FAMILIES, generate_scene
from egonav.sim.render import Lighting, MujocoRenderer
from egonav.sim.robot import RobotConfig

__all__ = ["DATASET_SEED_BASE", "FRAME_RATE_HZ", "HELDOUT_SEED_BASE", "drive", "export_dataset", "read_dataset_info"]

DATASET_SEED_BASE = 1000
HELDOUT_SEED_BASE = 5000
FRAME_RATE_HZ = 4.0
IMAGE_SIZE = (160, 120)
_MAX_OFFSET_M = 0.3
_RECOVERY_OFFSET_M = (0.35, 0.7)
_RECOVERY_EVERY_S = (8.0, 20.0)
_SPEED_RANGE_MPS = (0.2, 0.6)
_MEAN_SPEED = sum(_SPEED_RANGE_MPS) / 2  # m/s, converts the manoeuvres' time intervals to arc length
_WANDER_SLOPE, _VEER_SLOPE, _RETURN_SLOPE = 0.15, 0.6, 0.25  # offset change per metre travelled
_DRIVE_STEP_M = 0.02
_CONTROL_HZ = 20.0
_LOOKAHEAD = int(round(0.5 / _DRIVE_STEP_M))  # pursuit look-ahead, in reference points (0.5 m)
_MAX_TURN_RATE = np.radians(60.0)  # rad/s, driving and on the spot (15° per 4 Hz frame)
_SPOT_TURN_BEARING = np.radians(75.0)
_SWERVE_EVERY_S, _SWERVE_RATE, _SWERVE_DURATION_S, _SWERVE_CHECK_S = (1.5, 4.0), (0.8, 1.4), (0.6, 1.5), 3.0
_PATH_SMOOTHING_M, _OFFSET_SMOOTHING_M = 0.6, 0.15
_RAMP_HOLD_M = 1.2
_MAX_OFFSET_CURVATURE = 1.0  # rad/m: in tighter turns (and reversals) the robot keeps to the path


def drive(path: np.ndarray, free: FreeSpace, rng: np.random.Generator, *, swerving: bool = False) -> np.ndarray:
    """(T, 3) poses at 4 Hz along a dense path, driven the way a teleoperated robot moves.

    First a reference curve: the grid path smoothed (Gaussian, σ = 0.6 m of arc) so that its heading
    changes gradually instead of in 45° grid steps, plus a lateral offset that changes with a bounded slope
    per metre travelled:

    * wander: every 2–6 s a new offset target up to 0.3 m either side, approached at 0.15 m per metre;
    * recovery manoeuvres: every 8–20 s a veer to 0.35–0.7 m beside the route at 0.6 m per metre, then
      a slow return to the centre line at 0.25 m per metre.

    The offset profile is smoothed too (σ = 0.15 m); where an offset (or the smoothed path) would leave
    free space it fades out smoothly over about a metre, and so it does around turns tighter than 1 m
    radius and where the route reverses (an offset curve would fold there). By default the robot rides
    along the reference (``_follow``: speed changes, heading along it, turns on the spot where it
    reverses); with ``swerving`` a unicycle drives it by pure pursuit with frequent swerves that it
    corrects (``_pursue``), which gives far more steering. Either way the heading is that of the robot's
    own motion; 0.6° of camera jitter is added to it.
    """
    step = _DRIVE_STEP_M
    route = resample_path(path, step)
    centre = _smoothed(route, _PATH_SMOOTHING_M / step)
    back = _ramp(~free.is_free(centre), step)  # where smoothing cut a corner too tight: back to the route
    centre = centre * (1 - back[:, None]) + route * back[:, None]
    tangent = np.gradient(centre, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    offset = _smoothed(_offset_profile(len(centre), step, rng), _OFFSET_SMOOTHING_M / step)
    curvature = np.gradient(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))) / step  # rad/m
    offset = offset * (1 - _ramp(np.abs(curvature) > _MAX_OFFSET_CURVATURE, step))  # an offset curve folds there
    for _ in range(8):  # fade the offset out around places where it would leave free space
        points = centre + normal * offset[:, None]
        blocked = ~free.is_free(points)
        if not blocked.any():
            break
        offset = offset * (1 - _ramp(blocked, step))
    points[~free.is_free(points)] = centre[~free.is_free(points)]
    poses = _pursue(points, free, rng) if swerving else _follow(points, free, rng)
    poses[:, 2] += rng.normal(0.0, 0.01, len(poses))
    return poses


def _follow(reference: np.ndarray, free: FreeSpace, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) poses at 4 Hz that ride exactly along ``reference`` (points every ``_DRIVE_STEP_M``) at the
    scheduled speed, heading along it, turning on the spot at 60°/s where the route reverses."""
    step = _DRIVE_STEP_M
    samples, s, speed, next_change = [], 0.0, rng.uniform(*_SPEED_RANGE_MPS), 0.0
    arc_end = (len(reference) - 1) * step
    while s <= arc_end:
        t = len(samples) / FRAME_RATE_HZ
        if t >= next_change:
            speed, next_change = rng.uniform(*_SPEED_RANGE_MPS), t + rng.uniform(2.0, 6.0)
        samples.append(s)
        s += speed / FRAME_RATE_HZ
    index = np.asarray(samples) / step
    lo = np.floor(index).astype(int)
    hi = np.minimum(lo + 1, len(reference) - 1)
    w = (index - lo)[:, None]
    driven = reference[lo] * (1 - w) + reference[hi] * w
    outside = ~free.is_free(driven)  # a chord between two free samples can graze an obstacle cell
    driven[outside] = reference[lo[outside]]
    motion = np.gradient(reference, axis=0)
    heading = np.unwrap(np.arctan2(motion[:, 1], motion[:, 0]))
    heading = heading[lo] * (1 - w[:, 0]) + heading[hi] * w[:, 0]
    return _turns_in_place(np.column_stack([driven, heading]), _MAX_TURN_RATE / FRAME_RATE_HZ)


def _turns_in_place(poses: np.ndarray, max_turn: float) -> np.ndarray:
    """Where the heading jumps by more than ``max_turn`` (rad) between frames (the route reverses at a
    dead end), insert frames that rotate on the spot in steps of at most ``max_turn``."""
    out = [poses[:1]]
    for prev, cur in zip(poses[:-1], poses[1:]):
        turn = np.angle(np.exp(1j * (cur[2] - prev[2])))
        steps = int(np.ceil(abs(turn) / max_turn))
        if steps > 1:
            fractions = np.arange(1, steps) / steps
            out.append(np.column_stack([np.full((steps - 1, 2), prev[:2]), prev[2] + turn * fractions]))
        out.append(cur[None])
    return np.concatenate(out)


def _pursue(reference: np.ndarray, free: FreeSpace, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) poses at 4 Hz of a unicycle that follows ``reference`` (points every ``_DRIVE_STEP_M``).

    Pure pursuit at 20 Hz towards the reference point 0.5 m ahead of the nearest one, at the scheduled
    speed times the cosine of the bearing to it, turning at most 60°/s; where that bearing exceeds 75° (the
    route reverses) the robot turns on the spot. Every 1.5–4 s the driver swerves: an extra turn rate of
    0.8–1.4 rad/s for 0.6–1.5 s, which the pursuit then corrects, so the robot often faces away from its
    route and steers back onto it; a swerve starts only if a 3 s rollout of it never needs a step that
    would leave free space.
    """
    per_frame = int(round(_CONTROL_HZ / FRAME_RATE_HZ))
    first = reference[min(_LOOKAHEAD, len(reference) - 1)] - reference[0]
    state = np.array([*reference[0], np.arctan2(first[1], first[0])])
    near, frames = 0, []
    speed, next_change = rng.uniform(*_SPEED_RANGE_MPS), _steps(rng.uniform(2.0, 6.0))
    swerve, swerve_end, next_swerve = 0.0, 0, _steps(rng.uniform(*_SWERVE_EVERY_S))
    max_steps = _steps(len(reference) * _DRIVE_STEP_M / _SPEED_RANGE_MPS[0] + 120.0)
    for step in range(max_steps):
        if near >= len(reference) - 1:
            break
        if step % per_frame == 0:
            frames.append(state)
        if step >= next_change:
            speed, next_change = rng.uniform(*_SPEED_RANGE_MPS), step + _steps(rng.uniform(2.0, 6.0))
        if step >= next_swerve:
            rate = rng.choice([-1.0, 1.0]) * rng.uniform(*_SWERVE_RATE)
            duration = _steps(rng.uniform(*_SWERVE_DURATION_S))
            if _swerve_is_safe(state, near, speed, rate, duration, reference, free):
                swerve, swerve_end = rate, step + duration
                next_change = max(next_change, step + _steps(_SWERVE_CHECK_S))  # keep the rollout's speed
            next_swerve = step + _steps(rng.uniform(*_SWERVE_EVERY_S))
        state, near, _ = _pursuit_step(state, near, speed, swerve if step < swerve_end else 0.0, reference, free)
    frames.append(state)
    return np.array(frames)


def _steps(seconds: float) -> int:
    """Control steps (20 Hz) in ``seconds``."""
    return int(round(seconds * _CONTROL_HZ))


def _pursuit_step(state: np.ndarray, near: int, speed: float, extra_turn: float, reference: np.ndarray,
                  free: FreeSpace) -> tuple[np.ndarray, int, bool]:
    """One 20 Hz step of the pursuit: the next (x, y, yaw), the nearest reference index, and whether the
    step towards the 0.5 m look-ahead point would have left free space. Then the closer look-ahead points
    (0.25, 0.125 m) are tried, and if those are blocked too the robot turns to and creeps onto the route."""
    ahead = reference[near:near + 2 * _LOOKAHEAD]
    near += int(np.argmin(np.linalg.norm(ahead - state[:2], axis=1)))
    dt = 1.0 / _CONTROL_HZ
    for lookahead in (_LOOKAHEAD, _LOOKAHEAD // 2, _LOOKAHEAD // 4):
        bearing = _bearing(state, reference[min(near + lookahead, len(reference) - 1)])
        if abs(bearing) > _SPOT_TURN_BEARING:
            if lookahead == _LOOKAHEAD:
                return _turned(state, bearing), near, False
            break
        v = speed * np.cos(bearing)
        w = np.clip(2.0 * v * np.sin(bearing) / (lookahead * _DRIVE_STEP_M) + extra_turn, -_MAX_TURN_RATE,
                    _MAX_TURN_RATE)
        mid = state[2] + w * dt / 2
        moved = np.array([state[0] + v * dt * np.cos(mid), state[1] + v * dt * np.sin(mid), state[2] + w * dt])
        if free.is_free(moved[:2]):
            return moved, near, lookahead != _LOOKAHEAD
    goal = reference[min(near + 1, len(reference) - 1)]
    bearing = _bearing(state, goal)
    if abs(bearing) > _MAX_TURN_RATE * dt:
        return _turned(state, bearing), near, True
    heading = state[2] + bearing
    reach = min(speed * dt, float(np.linalg.norm(goal - state[:2])))
    crept = np.array([state[0] + reach * np.cos(heading), state[1] + reach * np.sin(heading), heading])
    return (crept if free.is_free(crept[:2]) else state), near, True


def _bearing(state: np.ndarray, point: np.ndarray) -> float:
    """Angle (rad, in [−π, π)) of ``point`` seen from the pose ``state`` (x, y, yaw)."""
    d = point - state[:2]
    return wrap_angle(np.arctan2(d[1], d[0]) - state[2])


def _turned(state: np.ndarray, bearing: float) -> np.ndarray:
    """The pose after one control step of turning on the spot towards ``bearing`` (rad) at the top rate."""
    turn = np.sign(bearing) * min(_MAX_TURN_RATE / _CONTROL_HZ, abs(bearing))
    return np.array([state[0], state[1], state[2] + turn])


def _swerve_is_safe(state: np.ndarray, near: int, speed: float, rate: float, duration: int,
                    reference: np.ndarray, free: FreeSpace) -> bool:
    """Whether a swerve (``rate`` rad/s for ``duration`` control steps) and the pursuit's correction after it
    run for ``_SWERVE_CHECK_S`` seconds without a step that would leave free space."""
    for k in range(_steps(_SWERVE_CHECK_S)):
        state, near, blocked = _pursuit_step(state, near, speed, rate if k < duration else 0.0, reference, free)
        if blocked:
            return False
    return True


def _offset_profile(n: int, step: float, rng: np.random.Generator) -> np.ndarray:
    """(n,) lateral offset (m, left positive) every ``step`` metres of arc: wander and recoveries."""
    offset = np.zeros(n)
    current, target, slope, returning = 0.0, 0.0, _WANDER_SLOPE, False
    next_wander = rng.uniform(2.0, 6.0) * _MEAN_SPEED
    next_recovery = rng.uniform(*_RECOVERY_EVERY_S) * _MEAN_SPEED
    for k in range(n):
        s = k * step
        if s >= next_recovery:
            target = rng.choice([-1.0, 1.0]) * rng.uniform(*_RECOVERY_OFFSET_M)
            slope, returning = _VEER_SLOPE, True
            next_recovery = s + rng.uniform(*_RECOVERY_EVERY_S) * _MEAN_SPEED
        elif s >= next_wander and not returning:
            target, slope = rng.uniform(-_MAX_OFFSET_M, _MAX_OFFSET_M), _WANDER_SLOPE
            next_wander = s + rng.uniform(2.0, 6.0) * _MEAN_SPEED
        current += np.clip(target - current, -slope * step, slope * step)
        if returning and abs(current - target) < 1e-9:  # reached the side (or back): next phase
            if target != 0.0:
                target, slope = 0.0, _RETURN_SLOPE
            else:
                returning, slope = False, _WANDER_SLOPE
        offset[k] = current
    return offset


def _ramp(mask: np.ndarray, step: float) -> np.ndarray:
    """(n,) weights in [0, 1]: 1 within ``_RAMP_HOLD_M`` of the True samples, falling smoothly to 0 over
    about as far again (so a correction applied with it never makes the drive jump)."""
    if not mask.any():
        return np.zeros(len(mask))
    sigma = _RAMP_HOLD_M / 4 / step
    held = ndimage.maximum_filter1d(mask.astype(float), size=2 * int(round(4 * sigma)) + 1, mode="nearest")
    return np.maximum(_smoothed(held, sigma), mask)


def _smoothed(values: np.ndarray, sigma_samples: float) -> np.ndarray:
    """Gaussian smoothing along the first axis, edges held (no shrinking of the ends)."""
    return ndimage.gaussian_filter1d(values, sigma_samples, axis=0, mode="nearest")


def export_dataset(out_dir: Path, num_scenes: int, *, trajectories_per_scene: int = 2, seed: int = 0,
                   held_out: bool = False, swerving: bool = False,
                   progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write ``num_scenes × trajectories_per_scene`` trajectories (families in turn); return their folders.

    Scene ``k`` has seed ``DATASET_SEED_BASE + k`` (training) or ``HELDOUT_SEED_BASE + k`` (``held_out``,
    for evaluation); ``seed`` varies only the drives; ``swerving`` selects the swerving drives (``drive``),
    recorded as ``drive_style`` in ``dataset.yaml``. Resuming into a folder of the other style is refused.
    """
    if num_scenes > HELDOUT_SEED_BASE - DATASET_SEED_BASE:
        raise ValueError(f"at most {HELDOUT_SEED_BASE - DATASET_SEED_BASE} training scenes (seeds "
                         f"{DATASET_SEED_BASE}…{HELDOUT_SEED_BASE - 1}); got {num_scenes}")
    style = "swerving" if swerving else "tour"
    info_path = out_dir / "dataset.yaml"
    if info_path.is_file():
        existing = (yaml.safe_load(info_path.read_text()) or {}).get("drive_style", "tour")
        if existing != style:
            raise ValueError(f"{out_dir} holds {existing!r} drives; refusing to add {style!r} drives to it")
    base = HELDOUT_SEED_BASE if held_out else DATASET_SEED_BASE
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = RobotConfig(width_px=IMAGE_SIZE[0], height_px=IMAGE_SIZE[1])
    families = list(FAMILIES)
    written, spacings = [], []
    for k in range(num_scenes):
        family, scene_seed = families[k % len(families)], base + k
        scene = generate_scene(family, scene_seed)
        free = FreeSpace.from_scene(scene, robot.radius_m, robot.height_m)
        renderer = None
        for j in range(trajectories_per_scene):
            folder = out_dir / f"{family}{scene_seed}_{j}"
            rng = np.random.default_rng([seed, k, j])
            poses = drive(tour_path(scene, free, rng), free, rng, swerving=swerving)
            spacings.append(float(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1).mean()))
            if folder.exists():
                written.append(folder)
                continue
            renderer = renderer or MujocoRenderer(scene, robot)
            renderer.set_lighting(Lighting.shifted() if rng.random() < 0.3 else Lighting())
            staging = out_dir / f".{folder.name}.writing"
            shutil.rmtree(staging, ignore_errors=True)
            staging.mkdir()
            for i, pose in enumerate(poses):
                Image.fromarray(renderer.render(pose, labels=False).rgb).save(staging / f"{i}.jpg", quality=95)
            with open(staging / "traj_data.pkl", "wb") as f:
                pickle.dump({"position": poses[:, :2].astype(np.float64), "yaw": poses[:, 2].astype(np.float64)}, f)
            staging.rename(folder)
            written.append(folder)
            if progress:
                progress(f"{folder.name}: {len(poses)} frames")
        if renderer is not None:
            renderer.close()
    info = {"name": "egonav_sim", "metric_waypoint_spacing": round(float(np.mean(spacings)), 4),
            "frame_rate_hz": FRAME_RATE_HZ, "image_size": list(IMAGE_SIZE), "trajectories": len(written),
            "drive_style": style}
    with atomic_write(info_path, "w") as f:
        f.write(yaml.safe_dump(info, sort_keys=False))
    return written


def read_dataset_info(folder: str | Path) -> dict:
    """The ``dataset.yaml`` of an exported dataset as a mapping (ValueError naming the file when it is
    missing or not a mapping with ``metric_waypoint_spacing``)."""
    path = Path(folder) / "dataset.yaml"
    if not path.is_file():
        raise ValueError(f"{folder}: not an exported dataset (no dataset.yaml)")
    try:
        info = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path} is not valid YAML: {err}") from None
    if not isinstance(info, dict) or "metric_waypoint_spacing" not in info:
        raise ValueError(f"{path}: expected a mapping with metric_waypoint_spacing")
    return info
