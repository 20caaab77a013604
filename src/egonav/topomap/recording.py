"""Reading a user's recording: a folder of images plus a CSV of timestamps and poses.

CSV columns (header required; extra columns are ignored):

* ``image``: file name in the images folder (required);
* ``timestamp``: seconds (required);
* ``x``, ``y``: world position in metres; ``yaw``: heading in radians, CCW from +x (required);
* ``depth``: file name in the depth folder (optional; default: the image's stem with ``.png`` or ``.npy``);
* ``sequence``: integer id of the drive the frame belongs to (optional; default 0). Frames of one
  sequence are taken in timestamp order; each sequence becomes a chain of nodes.

Reading checks every row and every file's header (sizes agree) but decodes no pixels: a frame's images are
decoded when it is used, so building a map decodes only the frames it keeps and its memory grows with the
map, not with the recording.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from egonav.topomap.io import read_depth, read_rgb

__all__ = ["RecordedFrame", "RecordingError", "read_recording"]

REQUIRED_COLUMNS = ("image", "timestamp", "x", "y", "yaw")
DEFAULT_MAX_STEP_M = 2.0  # a larger jump between consecutive frames of a drive is a broken pose stream


class RecordingError(ValueError):
    """The recording folder or its CSV is malformed; the message names the file, row and column."""


@dataclass(frozen=True, eq=False)
class RecordedFrame:
    """One frame of a recording on disk: pose (x, y, yaw; m, rad) and time (s) read, images decoded on access
    (``rgb``: H×W×3 uint8, ``depth``: H×W float32 metres or None), each access a fresh decode."""

    image_path: Path
    depth_path: Path | None
    pose: tuple[float, float, float]
    timestamp_s: float
    where: str  # "POSES.csv: row N", for errors

    @property
    def rgb(self) -> np.ndarray:
        try:
            return read_rgb(self.image_path)
        except ValueError as err:
            raise RecordingError(f"{self.where}: {err}") from None

    @property
    def depth(self) -> np.ndarray | None:
        if self.depth_path is None:
            return None
        try:
            return read_depth(self.depth_path)
        except ValueError as err:
            raise RecordingError(f"{self.where}: {err}") from None


def _stored_size(path: Path) -> tuple[int, int]:
    """(height, width) of an image or .npy file from its header (no pixels decoded); ValueError if unreadable."""
    try:
        if path.suffix == ".npy":
            shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
            return (shape[0], shape[1]) if len(shape) >= 2 else (shape[0], 0)
        with Image.open(path) as img:
            return img.height, img.width
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as err:
        raise ValueError(f"{path}: not a readable image (truncated or corrupt?): {err}") from None


def read_recording(images_dir: str | Path, poses_csv: str | Path, depth_dir: str | Path | None = None, *,
                   max_step_m: float = DEFAULT_MAX_STEP_M) -> list[list[RecordedFrame]]:
    """Read a recording as a list of sequences of frames (each sorted by timestamp; images decoded on use).

    Raises:
        RecordingError: naming the file, row and column: a missing or unreadable file, a malformed value,
            images of different sizes, depth of another size, or consecutive poses of one drive more than
            ``max_step_m`` apart (metres; pass a larger value for sparse recordings). A file whose pixels
            cannot be decoded, or depth in another unit, raises it (naming the row) when the frame is used.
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
    sequences: dict[int, list[tuple[float, int, RecordedFrame]]] = {}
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
        where = f"{poses_csv}: row {number}"
        try:
            size = _stored_size(image_path)
        except ValueError as err:
            raise RecordingError(f"{where}: {err}") from None
        if first_shape is None:
            first_shape = (size, image_path)
        elif size != first_shape[0]:
            raise RecordingError(f"{where}: image {image_path} is {size[1]}×{size[0]}, "
                                 f"{first_shape[1].name} is {first_shape[0][1]}×{first_shape[0][0]} (a map needs one size)")
        depth_path = None
        if depth_dir is not None:
            depth_path = _depth_path(Path(depth_dir), row, image_path)
            if depth_path is None:
                raise RecordingError(f"{where}: no depth file for {row['image']} in {depth_dir}")
            try:
                depth_size = _stored_size(depth_path)
            except ValueError as err:
                raise RecordingError(f"{where}: {err}") from None
            if depth_size != size:
                raise RecordingError(f"{depth_path}: depth is {depth_size}, image {image_path} is {size}")
        frame = RecordedFrame(image_path, depth_path, (values["x"], values["y"], values["yaw"]), values["timestamp"], where)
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
