"""Checks for implementers of a stage protocol: what a custom backend gets wrong, said in plain words.

``check_descriptor``, ``check_predictor`` and ``check_segmenter`` drive a backend through the calls the agent
makes, on synthetic frames (a textured floor in front of a wall, seeded), and raise :class:`CheckFailed`
listing every problem found (an empty list means the backend honours the protocol). Run them in the
backend's own tests; ``docs/extending.md`` shows how.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from egonav.geometry import CameraMount, PinholeCamera, Pose2D, pixel_rays_base

__all__ = ["CheckFailed", "SyntheticFrame", "check_descriptor", "check_predictor", "check_segmenter",
           "synthetic_frame"]

DEFAULT_CAMERA = PinholeCamera.from_fov(320, 240, 90.0)
DEFAULT_MOUNT = CameraMount(height_m=0.88, pitch_down_deg=20.0)
WALL_DISTANCE_M = 3.0
FLOOR_LABEL, WALL_LABEL = 1, 2


class CheckFailed(AssertionError):
    """A backend does not honour its protocol; ``problems`` lists each finding."""

    def __init__(self, what: str, problems: list[str]) -> None:
        self.problems = problems
        super().__init__(f"{what} fails {len(problems)} check(s):\n" + "\n".join(f"  - {p}" for p in problems))


@dataclass(frozen=True, eq=False)
class SyntheticFrame:
    """A flat floor up to a wall ``WALL_DISTANCE_M`` ahead: RGB uint8, planar depth float32 (m), labels uint8."""

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray


def synthetic_frame(camera: PinholeCamera = DEFAULT_CAMERA, mount: CameraMount = DEFAULT_MOUNT,
                    seed: int = 0) -> SyntheticFrame:
    """The floor-and-wall frame the checks use, with seeded texture noise."""
    rays = pixel_rays_base(camera, mount).reshape(camera.height, camera.width, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        floor_t = np.where(rays[..., 2] < 0, -mount.height_m / rays[..., 2], np.inf)
    wall_t = (WALL_DISTANCE_M - mount.forward_m) / np.maximum(rays[..., 0], 1e-6)
    floor = floor_t < wall_t
    depth = np.minimum(floor_t, wall_t).astype(np.float32)
    rng = np.random.default_rng(seed)
    base = np.where(floor[..., None], np.array([150, 120, 90]), np.array([210, 205, 195]))
    rgb = np.clip(base + rng.normal(0, 12, base.shape), 0, 255).astype(np.uint8)
    return SyntheticFrame(rgb, depth, np.where(floor, FLOOR_LABEL, WALL_LABEL).astype(np.uint8))


def _problems_of(checks: list[Callable[[], str | None]]) -> list[str]:
    """Run each check; a check returns a problem or None, and one that raises is a problem too."""
    problems = []
    for check in checks:
        try:
            problem = check()
        except Exception as err:  # the point of a checker: report what the backend raised
            problem = f"{check.__doc__ or check.__name__}: raised {type(err).__name__}: {err}"
        if problem:
            problems.append(problem)
    return problems


def _raise_if(what: str, problems: list[str]) -> None:
    if problems:
        raise CheckFailed(what, problems)


def _has_name(backend) -> str | None:
    name = getattr(backend, "name", None)
    return None if isinstance(name, str) and name else f"'name' must be a non-empty string, got {name!r}"


def check_descriptor(backend) -> None:
    """Check a descriptor backend (``name``, ``dim``, ``describe(images) → (N, dim)`` unit-L2 float32)."""
    frames = [synthetic_frame(seed=s).rgb for s in range(3)]

    def dim() -> str | None:
        d = getattr(backend, "dim", None)
        return None if isinstance(d, (int, np.integer)) and d > 0 else f"'dim' must be a positive integer, got {d!r}"

    def output() -> str | None:
        """describe(3 images)"""
        out = backend.describe(frames)
        if not isinstance(out, np.ndarray) or out.dtype != np.float32:
            return f"describe must return a float32 array, got {type(out).__name__} {getattr(out, 'dtype', '')}"
        if out.shape != (len(frames), backend.dim):
            return f"describe of {len(frames)} images must be ({len(frames)}, dim={backend.dim}), got {out.shape}"
        if not np.isfinite(out).all():
            return "describe returned NaN or inf"
        norms = np.linalg.norm(out, axis=1)
        if not np.allclose(norms, 1.0, atol=1e-3):
            return f"descriptors must have unit L2 norm (the matcher uses dot products), got norms {norms.round(4)}"
        return None

    def batch_independent() -> str | None:
        """describe one image alone and in a batch"""
        alone, batch = backend.describe(frames[:1])[0], backend.describe(frames)[0]
        return None if np.allclose(alone, batch, atol=1e-4) else "an image's descriptor depends on its batch"

    def distinguishes() -> str | None:
        """describe two different images"""
        out = backend.describe([frames[0], np.ascontiguousarray(frames[0][:, ::-1])])
        return "a mirrored image has the same descriptor (is the image used?)" if np.allclose(out[0], out[1]) else None

    def rejects_bad_input() -> str | None:
        """describe a grey H×W image"""
        try:
            backend.describe([frames[0][..., 0]])
        except ValueError:
            return None
        return "describe must raise ValueError for an image that is not H×W×3 uint8 (egonav.vpr.base.check_images)"

    _raise_if(f"descriptor {getattr(backend, 'name', backend)!r}", _problems_of(
        [lambda: _has_name(backend), dim, output, batch_independent, distinguishes, rejects_bad_input]))


def _finite_waypoint(prediction) -> str | None:
    from egonav.prediction.base import WaypointPrediction

    if not isinstance(prediction, WaypointPrediction):
        return f"predict must return a WaypointPrediction, got {type(prediction).__name__}"
    w, ws = np.asarray(prediction.waypoint), np.asarray(prediction.waypoints)
    if w.shape != (3,) or not np.isfinite(w).all():
        return f"waypoint must be 3 finite numbers (x m, y m, Δθ rad in the base frame), got {w!r}"
    if ws.ndim != 2 or ws.shape[1] != 3 or not np.isfinite(ws).all():
        return f"waypoints must be a finite (K, 3) array, got shape {ws.shape}"
    if not (np.abs(ws - w).max(axis=1) < 1e-9).any():
        return "waypoint must be one of the rows of waypoints (the one the agent drives to)"
    if prediction.distance is not None and not np.isfinite(prediction.distance):
        return f"distance must be None or finite, got {prediction.distance!r}"
    return None


def check_predictor(predictor, camera: PinholeCamera = DEFAULT_CAMERA) -> None:
    """Check a waypoint predictor (``name``, ``reset()``, ``push(rgb, time_s)``, ``predict(query)``) on 8
    frames at the 4 Hz context rate, the subgoal 1 m ahead."""
    from egonav.prediction.base import SubgoalQuery

    frames = [synthetic_frame(camera, seed=s).rgb for s in range(8)]
    query = SubgoalQuery(frames[-1], Pose2D(0.0, 0.0, 0.0), Pose2D(1.0, 0.0, 0.0), frames[-1])

    def episode():
        predictor.reset()
        for k, rgb in enumerate(frames):
            predictor.push(rgb, 0.25 * k)
        return predictor.predict(query)

    def valid() -> str | None:
        """reset, push 8 frames, predict"""
        return _finite_waypoint(episode())

    def repeatable() -> str | None:
        """two episodes with the same frames"""
        a, b = episode(), episode()
        same = np.allclose(np.asarray(a.waypoint), np.asarray(b.waypoint), atol=1e-5)
        return None if same else "the same frames after reset() give another waypoint (does reset forget the context?)"

    def first_frame() -> str | None:
        """predict after a single frame"""
        predictor.reset()
        predictor.push(frames[0], 0.0)
        return _finite_waypoint(predictor.predict(query))

    _raise_if(f"predictor {getattr(predictor, 'name', predictor)!r}", _problems_of(
        [lambda: _has_name(predictor), valid, repeatable, first_frame]))


def check_segmenter(segmenter, camera: PinholeCamera = DEFAULT_CAMERA, mount: CameraMount = DEFAULT_MOUNT) -> None:
    """Check a segmenter (``name``, ``reset()``, ``segment(rgb, depth, *, labels)``) on the floor-and-wall frame."""
    from egonav.perception.base import Segmentation

    frame = synthetic_frame(camera, mount)

    def run():
        return segmenter.segment(frame.rgb, frame.depth, labels=frame.labels)

    def valid() -> str | None:
        """segment(rgb, depth, labels=...)"""
        seg = run()
        if not isinstance(seg, Segmentation):
            return f"segment must return a Segmentation, got {type(seg).__name__}"
        shape = frame.depth.shape
        if not isinstance(seg.traversable, np.ndarray) or seg.traversable.dtype != bool or seg.traversable.shape != shape:
            return f"traversable must be a {shape} bool array, got {getattr(seg.traversable, 'shape', None)} " \
                   f"{getattr(seg.traversable, 'dtype', '')}"
        c = seg.confidence
        if not isinstance(c, np.ndarray) or c.dtype != np.float32 or c.shape != shape:
            return f"confidence must be a {shape} float32 array, got {getattr(c, 'shape', None)} {getattr(c, 'dtype', '')}"
        if not np.isfinite(c).all() or c.min() < 0 or c.max() > 1:
            return "confidence must lie in [0, 1] (an estimated probability of traversable)"
        if seg.classes is not None and np.shape(seg.classes) != shape:
            return f"classes must be None or {shape}, got {np.shape(seg.classes)}"
        return None

    def repeatable() -> str | None:
        """reset, segment; reset, segment"""
        segmenter.reset()
        a = run()
        segmenter.reset()
        b = run()
        return None if np.array_equal(a.traversable, b.traversable) else "reset() does not make segment repeatable"

    def rejects_bad_input() -> str | None:
        """segment with depth of another size"""
        try:
            segmenter.segment(frame.rgb, frame.depth[1:], labels=frame.labels[1:])
        except ValueError:
            return None
        return "segment must raise ValueError when depth and rgb differ in size (egonav.perception.base.check_rgbd)"

    _raise_if(f"segmenter {getattr(segmenter, 'name', segmenter)!r}", _problems_of(
        [lambda: _has_name(segmenter), valid, repeatable, rejects_bad_input]))
