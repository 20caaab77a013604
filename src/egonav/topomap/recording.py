"""Reading a user's recording: a folder of images plus a CSV of timestamps and poses.

CSV columns (header required; extra columns are ignored):

* ``image``: file name in the images folder (required);
* ``timestamp``: seconds (required);
* ``x``, ``y``: world position in metres; ``yaw``: heading in radians, CCW from +x (required);
* ``depth``: file name in the depth folder (optional; default: the image's stem with ``.png`` or ``.npy``);
* ``sequence``: integer id of the drive the frame belongs to (optional; default 0). Frames of one
  sequence are taken in timestamp order; each sequence becomes a chain of nodes.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from egonav.topomap.build import Frame
from egonav.topomap.io import read_depth, read_rgb

__all__ = ["RecordingError", "read_recording"]

REQUIRED_COLUMNS = ("image", "timestamp", "x", "y", "yaw")
DEFAULT_MAX_STEP_M = 2.0  # a larger jump between consecutive frames of a drive is a broken pose stream


class RecordingError(ValueError):
    """The recording folder or its CSV is malformed; the message names the file, row and column."""


def read_recording(images_dir: str | Path, poses_csv: str | Path, depth_dir: str | Path | None = None, *,
                   max_step_m: float = DEFAULT_MAX_STEP_M) -> list[list[Frame]]:
    """Load a recording as a list of sequences of frames (each sorted by timestamp).

    Raises:
        RecordingError: naming the file, row and column: a missing or unreadable file, a malformed value,
            images of different sizes, depth of another size or unit, or consecutive poses of one drive more
            than ``max_step_m`` apart (metres; pass a larger value for sparse recordings).
    """
    images_dir, poses_csv = Path(images_dir), Path(poses_csv)
    if not images_dir.is_dir():
        raise RecordingError(f"{images_dir}: images folder does not exist")
    if not poses_csv.is_file():
        raise RecordingError(f"{poses_csv}: poses CSV does not exist")
    try:
        with open(poses_csv, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise RecordingError(f"{poses_csv}: missing column(s) {missing}; required: {list(REQUIRED_COLUMNS)}")
            rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as err:
        raise RecordingError(f"{poses_csv}: not a readable UTF-8 CSV file ({err})") from None
    if not rows:
        raise RecordingError(f"{poses_csv}: no frames")
    sequences: dict[int, list[tuple[float, int, Frame]]] = {}
    first_shape: tuple[tuple[int, ...], Path] | None = None
    for number, row in enumerate(rows, start=2):
        values = {}
        for column in ("timestamp", "x", "y", "yaw"):
            try:
                values[column] = float(row[column])
            except (TypeError, ValueError):
                raise RecordingError(f"{poses_csv}: row {number}, column '{column}': {row[column]!r} is not a number") from None
            if not math.isfinite(values[column]):
                raise RecordingError(f"{poses_csv}: row {number}, column '{column}' is not finite")
        try:
            sequence = int(row.get("sequence") or 0)
        except ValueError:
            raise RecordingError(f"{poses_csv}: row {number}, column 'sequence': {row['sequence']!r} is not an integer") from None
        image_path = images_dir / row["image"]
        if not image_path.is_file():
            raise RecordingError(f"{poses_csv}: row {number}: image {image_path} does not exist")
        try:
            rgb = read_rgb(image_path)
        except ValueError as err:
            raise RecordingError(f"{poses_csv}: row {number}: {err}") from None
        if first_shape is None:
            first_shape = (rgb.shape, image_path)
        elif rgb.shape != first_shape[0]:
            raise RecordingError(f"{poses_csv}: row {number}: image {image_path} is {rgb.shape[1]}×{rgb.shape[0]}, "
                                 f"{first_shape[1].name} is {first_shape[0][1]}×{first_shape[0][0]} (a map needs one size)")
        depth = None
        if depth_dir is not None:
            depth_path = _depth_path(Path(depth_dir), row, image_path)
            if depth_path is None:
                raise RecordingError(f"{poses_csv}: row {number}: no depth file for {row['image']} in {depth_dir}")
            try:
                depth = read_depth(depth_path)
            except ValueError as err:
                raise RecordingError(f"{poses_csv}: row {number}: {err}") from None
            if depth.shape != rgb.shape[:2]:
                raise RecordingError(f"{depth_path}: depth is {depth.shape}, image {image_path} is {rgb.shape[:2]}")
        frame = Frame(rgb, depth, (values["x"], values["y"], values["yaw"]), values["timestamp"])
        sequences.setdefault(sequence, []).append((values["timestamp"], number, frame))
    ordered = [sorted(frames, key=lambda tnf: tnf[0]) for _, frames in sorted(sequences.items())]
    for frames in ordered:
        for (_, _, a), (_, row_b, b) in zip(frames, frames[1:]):
            step = math.dist(a.pose[:2], b.pose[:2])
            if step > max_step_m:
                raise RecordingError(f"{poses_csv}: row {row_b}: the pose jumps {step:.2f} m from the previous frame "
                                     f"of its drive (more than {max_step_m:g} m; --max-step-m allows larger steps)")
    return [[f for _, _, f in frames] for frames in ordered]


def _depth_path(depth_dir: Path, row: dict, image_path: Path) -> Path | None:
    if row.get("depth"):
        path = depth_dir / row["depth"]
        return path if path.is_file() else None
    for suffix in (".png", ".npy"):
        path = depth_dir / (image_path.stem + suffix)
        if path.is_file():
            return path
    return None
