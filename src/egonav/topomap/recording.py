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


class RecordingError(ValueError):
    """The recording folder or its CSV is malformed; the message names the file, row and column."""


def read_recording(images_dir: str | Path, poses_csv: str | Path, depth_dir: str | Path | None = None) -> list[list[Frame]]:
    """Load a recording as a list of sequences of frames (each sorted by timestamp)."""
    images_dir, poses_csv = Path(images_dir), Path(poses_csv)
    if not images_dir.is_dir():
        raise RecordingError(f"{images_dir}: images folder does not exist")
    if not poses_csv.is_file():
        raise RecordingError(f"{poses_csv}: poses CSV does not exist")
    with open(poses_csv, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise RecordingError(f"{poses_csv}: missing column(s) {missing}; required: {list(REQUIRED_COLUMNS)}")
        rows = list(reader)
    if not rows:
        raise RecordingError(f"{poses_csv}: no frames")
    sequences: dict[int, list[tuple[float, Frame]]] = {}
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
        rgb = read_rgb(image_path)
        depth = None
        if depth_dir is not None:
            depth_path = _depth_path(Path(depth_dir), row, image_path)
            if depth_path is None:
                raise RecordingError(f"{poses_csv}: row {number}: no depth file for {row['image']} in {depth_dir}")
            depth = read_depth(depth_path)
            if depth.shape != rgb.shape[:2]:
                raise RecordingError(f"{depth_path}: depth is {depth.shape}, image {image_path} is {rgb.shape[:2]}")
        frame = Frame(rgb, depth, (values["x"], values["y"], values["yaw"]), values["timestamp"])
        sequences.setdefault(sequence, []).append((values["timestamp"], frame))
    return [[f for _, f in sorted(frames, key=lambda tf: tf[0])] for _, frames in sorted(sequences.items())]


def _depth_path(depth_dir: Path, row: dict, image_path: Path) -> Path | None:
    if row.get("depth"):
        path = depth_dir / row["depth"]
        return path if path.is_file() else None
    for suffix in (".png", ".npy"):
        path = depth_dir / (image_path.stem + suffix)
        if path.is_file():
            return path
    return None
