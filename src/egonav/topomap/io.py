"""On-disk map format (a folder) with atomic writes and validating loads.

Layout of ``MAPDIR`` (format version 1)::

    map.json          {"format": "egonav-topomap", "version": 1, "num_nodes", "num_views", "num_edges",
                       "descriptors": null | {"file", "backend", "dim"},
                       "camera": absent | {"width", "height", "fx", "fy", "cx", "cy"} (pixels)}
    nodes.csv         node,x,y,yaw               (metres, radians, world frame)
    views.csv         view,node,sequence,frame,timestamp_s,yaw,rgb,depth
    edges.csv         a,b                        (undirected, a < b)
    rgb/NNNNNN.png    8-bit RGB
    depth/NNNNNN.png  16-bit depth in millimetres, 0 = invalid (present where recorded)
    descriptors-*.npy float32 (num_views, dim), rows in view order

A map is written into a sibling temporary folder and moved into place only when complete, so a crash
mid-write leaves the previous map intact.
"""

from __future__ import annotations

import csv
import dataclasses
import errno
import json
import os
import shutil
import uuid
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from egonav.files import atomic_write, remove_debris, temporary_name
from egonav.geometry import PinholeCamera
from egonav.topomap.graph import DescriptorSet, MapView, TopoMap

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MapFormatError",
    "depth_millimetres",
    "load_topomap",
    "read_depth",
    "read_rgb",
    "save_descriptors",
    "save_topomap",
    "write_depth_png",
]

FORMAT_NAME = "egonav-topomap"
FORMAT_VERSION = 1
DEPTH_PNG_SCALE = 1000.0  # millimetres per metre
_MAX_DEPTH_PNG_M = 65.535


class MapFormatError(ValueError):
    """A map folder is missing, corrupt or inconsistent; the message names the file and the problem."""


DEPTH_ENCODINGS = "16-bit PNG/TIFF in millimetres (0 = invalid) or .npy float32/float64 metres"
MAX_PLAUSIBLE_MEDIAN_DEPTH_M = 20.0  # a larger median of a float depth file is millimetres, not metres


def _open_image(path: Path, mode: str | None = None) -> tuple[np.ndarray, str]:
    """(pixels, the file's mode) of a fully decoded image, converted to ``mode`` when given."""
    try:
        with Image.open(path) as img:
            img.load()
            return np.asarray(img.convert(mode) if mode else img), img.mode
    except FileNotFoundError:
        raise ValueError(f"{path}: no such image file") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise ValueError(f"{path}: not a readable image (truncated or corrupt?): {err}") from None


def read_rgb(path: Path) -> np.ndarray:
    """An 8-bit RGB image file → H×W×3 uint8 (grey and RGBA are converted).

    Raises:
        ValueError: the file is missing, undecodable or truncated.
    """
    return _open_image(Path(path), "RGB")[0].astype(np.uint8, copy=False)


def read_depth(path: Path) -> np.ndarray:
    """A depth file → H×W float32 metres, NaN invalid.

    Accepted: ``DEPTH_ENCODINGS``. ``.npy``: 0, negative, inf → NaN; integer arrays (millimetres?) and a
    median above ``MAX_PLAUSIBLE_MEDIAN_DEPTH_M`` are refused. Images: 16-bit (0 → NaN); 8-bit is refused.
    """
    path = Path(path)
    if path.suffix == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise ValueError(f"{path}: no such depth file") from None
        except (ValueError, OSError, EOFError) as err:
            raise ValueError(f"{path}: not a readable .npy array (truncated or corrupt?): {err}") from None
        if not np.issubdtype(raw.dtype, np.floating):
            raise ValueError(f"{path}: .npy depth must be float metres, got {raw.dtype} (millimetres? accepted: "
                             f"{DEPTH_ENCODINGS})")
        depth = raw.astype(np.float32)
    else:
        raw, mode = _open_image(path)
        if raw.dtype not in (np.uint16, np.int32, np.uint32) and mode not in ("I;16", "I"):
            raise ValueError(f"{path}: depth images must be 16-bit millimetres, got mode {mode} (accepted: "
                             f"{DEPTH_ENCODINGS})")
        depth = raw.astype(np.float32) / DEPTH_PNG_SCALE
    if depth.ndim != 2:
        raise ValueError(f"{path}: depth must be a single-channel H×W image, got shape {depth.shape}")
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    if path.suffix == ".npy" and np.isfinite(depth).any() and np.nanmedian(depth) > MAX_PLAUSIBLE_MEDIAN_DEPTH_M:
        raise ValueError(f"{path}: median depth {np.nanmedian(depth):.4g} m is implausible for metres (millimetres? "
                         f"accepted: {DEPTH_ENCODINGS})")
    return depth


def depth_millimetres(depth: np.ndarray) -> np.ndarray:
    """H×W metres (NaN invalid) → H×W uint16 millimetres, 0 invalid, clipped at 65.535 m."""
    mm = np.where(np.isfinite(depth), np.clip(np.nan_to_num(depth), 0.0, _MAX_DEPTH_PNG_M) * DEPTH_PNG_SCALE, 0.0)
    return np.round(mm).astype(np.uint16)


def write_depth_png(path: Path, depth: np.ndarray) -> None:
    """H×W metres (NaN invalid) → 16-bit PNG in millimetres (0 invalid), the encoding read_depth reads."""
    Image.fromarray(depth_millimetres(depth)).save(path)


def save_topomap(topomap: TopoMap, map_dir: str | os.PathLike) -> Path:
    """Write ``topomap`` to ``map_dir`` atomically (replacing an existing map there)."""
    target = Path(map_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_debris(target.parent, f".{target.name}.writing-")  # left by interrupted earlier writes
    remove_debris(target.parent, f".{target.name}.old-")
    staging = target.parent / temporary_name(f".{target.name}.writing-")
    staging.mkdir()
    try:
        _write_contents(topomap, staging)
        _swap_into_place(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def _write_contents(topomap: TopoMap, folder: Path) -> None:
    (folder / "rgb").mkdir()
    (folder / "depth").mkdir()
    with open(folder / "nodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["node", "x", "y", "yaw"])
        for i, (x, y, yaw) in enumerate(topomap.poses):
            w.writerow([i, repr(float(x)), repr(float(y)), repr(float(yaw))])
    with open(folder / "edges.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["a", "b"])
        w.writerows(topomap.edges.tolist())
    with open(folder / "views.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["view", "node", "sequence", "frame", "timestamp_s", "yaw", "rgb", "depth"])
        for v, (view, node) in enumerate(zip(topomap.views, topomap.view_node)):
            rgb_name = f"rgb/{v:06d}.png"
            Image.fromarray(view.rgb).save(folder / rgb_name)
            depth_name = ""
            if view.depth is not None:
                depth_name = f"depth/{v:06d}.png"
                write_depth_png(folder / depth_name, view.depth)
            w.writerow([v, int(node), view.sequence, view.frame, repr(view.timestamp_s), repr(view.yaw), rgb_name,
                        depth_name])
    descriptors = None
    if topomap.descriptors is not None:
        descriptors = _write_descriptor_file(folder, topomap.descriptors)
    _write_json(folder / "map.json", _header(topomap, descriptors))


def _header(topomap: TopoMap, descriptors: dict | None) -> dict:
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "num_nodes": topomap.num_nodes,
        "num_views": len(topomap.views),
        "num_edges": topomap.num_edges,
        "descriptors": descriptors,
        **({} if topomap.camera is None else {"camera": dataclasses.asdict(topomap.camera)}),
    }


def _write_descriptor_file(folder: Path, descriptors: DescriptorSet) -> dict:
    name = f"descriptors-{uuid.uuid4().hex[:8]}.npy"
    with open(folder / name, "wb") as f:
        np.save(f, descriptors.vectors, allow_pickle=False)
        f.flush()
        os.fsync(f.fileno())
    return {"file": name, "backend": descriptors.backend, "dim": descriptors.dim}


def _write_json(path: Path, data: dict) -> None:
    with atomic_write(path, "w") as f:
        json.dump(data, f, indent=2)


def _swap_into_place(staging: Path, target: Path, attempts: int = 20) -> None:
    """Move the complete ``staging`` folder onto ``target``, retiring the map there; another process
    writing the same map at the same time (benchmark workers) makes a round retry, never fail."""
    for _ in range(attempts):
        if target.exists():
            if not (target / "map.json").exists():
                raise FileExistsError(f"{target} exists and is not an egonav map; refusing to replace it")
            retired = target.with_name(temporary_name(f".{target.name}.old-"))
            try:
                os.replace(target, retired)
            except FileNotFoundError:
                continue  # another writer moved it away first
            shutil.rmtree(retired, ignore_errors=True)
        try:
            os.replace(staging, target)
            return
        except OSError as err:
            if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
    raise OSError(f"{target}: could not be replaced in {attempts} attempts (other processes keep writing it)")


def save_descriptors(map_dir: str | os.PathLike, descriptors: DescriptorSet) -> None:
    """Store one descriptor per view in an existing map, atomically (the old descriptors stay until done)."""
    folder = Path(map_dir)
    header = _read_header(folder)
    if descriptors.vectors.shape[0] != header["num_views"]:
        raise ValueError(f"{descriptors.vectors.shape[0]} descriptors for a map of {header['num_views']} views")
    old = header.get("descriptors")
    header["descriptors"] = _write_descriptor_file(folder, descriptors)
    _write_json(folder / "map.json", header)
    if old and old.get("file") and old["file"] != header["descriptors"]["file"]:
        (folder / old["file"]).unlink(missing_ok=True)


def _read_header(folder: Path) -> dict:
    if not folder.is_dir():
        raise MapFormatError(f"{folder}: no such map folder")
    path = folder / "map.json"
    if not path.is_file():
        raise MapFormatError(f"{path}: missing (not an egonav map folder, or a write was interrupted)")
    try:
        header = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise MapFormatError(f"{path}: corrupt JSON ({err})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise MapFormatError(f"{path}: not an egonav map header (format field is not '{FORMAT_NAME}')")
    if header.get("version") != FORMAT_VERSION:
        raise MapFormatError(
            f"{path}: unknown map format version {header.get('version')!r}; this egonav reads version {FORMAT_VERSION}"
        )
    for key in ("num_nodes", "num_views", "num_edges"):
        if not isinstance(header.get(key), int) or header[key] < 0:
            raise MapFormatError(f"{path}: field '{key}' must be a non-negative integer, got {header.get(key)!r}")
    return header


def _read_table(path: Path, columns: list[str], expected_rows: int) -> list[dict[str, str]]:
    if not path.is_file():
        raise MapFormatError(f"{path}: missing")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != columns:
                raise MapFormatError(f"{path}: header is {reader.fieldnames}, expected {columns}")
            rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as err:
        raise MapFormatError(f"{path}: not a readable UTF-8 CSV file ({err})") from None
    if len(rows) != expected_rows:
        raise MapFormatError(f"{path}: {len(rows)} rows, map.json says {expected_rows} (truncated or edited file?)")
    for i, row in enumerate(rows):
        if None in row or any(row[c] is None for c in columns):
            raise MapFormatError(f"{path}: row {i + 2} has the wrong number of fields")
    return rows


def _parse(path: Path, row_number: int, column: str, text: str, kind: type) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        raise MapFormatError(f"{path}: row {row_number}, column '{column}': {text!r} is not a valid {kind.__name__}") from None
    if kind is float and not np.isfinite(value):
        raise MapFormatError(f"{path}: row {row_number}, column '{column}': {text!r} is not finite")
    return value


def load_topomap(map_dir: str | os.PathLike) -> TopoMap:
    """Read and validate a map folder.

    Raises:
        MapFormatError: naming the file and what is wrong (missing or corrupt files, unknown version,
            row counts that disagree with map.json, dangling edges, images of the wrong shape, a
            descriptor array of the wrong shape or dtype).
    """
    folder = Path(map_dir)
    header = _read_header(folder)
    n, nv, ne = header["num_nodes"], header["num_views"], header["num_edges"]
    if n == 0:
        raise MapFormatError(f"{folder / 'map.json'}: the map has no nodes")

    nodes_path = folder / "nodes.csv"
    poses = np.empty((n, 3))
    for i, row in enumerate(_read_table(nodes_path, ["node", "x", "y", "yaw"], n)):
        if _parse(nodes_path, i + 2, "node", row["node"], int) != i:
            raise MapFormatError(f"{nodes_path}: row {i + 2} has node {row['node']}, expected {i} (nodes must be 0..N-1 in order)")
        poses[i] = [_parse(nodes_path, i + 2, c, row[c], float) for c in ("x", "y", "yaw")]

    edges_path = folder / "edges.csv"
    edges = np.empty((ne, 2), dtype=np.int64)
    for i, row in enumerate(_read_table(edges_path, ["a", "b"], ne)):
        a, b = (_parse(edges_path, i + 2, c, row[c], int) for c in ("a", "b"))
        if not (0 <= a < n and 0 <= b < n):
            raise MapFormatError(f"{edges_path}: row {i + 2}: edge ({a}, {b}) refers to a node outside 0..{n - 1}")
        if a == b:
            raise MapFormatError(f"{edges_path}: row {i + 2}: edge joins node {a} to itself")
        edges[i] = (a, b)
    pairs = np.sort(edges, axis=1)
    _, first, counts = np.unique(pairs, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        a, b = pairs[first[np.argmax(counts > 1)]]
        raise MapFormatError(f"{edges_path}: edge ({a}, {b}) is listed more than once")

    views_path = folder / "views.csv"
    columns = ["view", "node", "sequence", "frame", "timestamp_s", "yaw", "rgb", "depth"]
    views: list[MapView] = []
    view_node = np.empty(nv, dtype=np.int64)
    image_shape: tuple[int, ...] | None = None
    for i, row in enumerate(_read_table(views_path, columns, nv)):
        r = i + 2
        if _parse(views_path, r, "view", row["view"], int) != i:
            raise MapFormatError(f"{views_path}: row {r} has view {row['view']}, expected {i}")
        node = _parse(views_path, r, "node", row["node"], int)
        if not 0 <= node < n:
            raise MapFormatError(f"{views_path}: row {r}: view {i} belongs to node {node}, outside 0..{n - 1}")
        rgb = _load_image(folder, row["rgb"], read_rgb, f"view {i} rgb")
        if image_shape is None:
            image_shape = rgb.shape
        elif rgb.shape != image_shape:
            raise MapFormatError(f"{folder / row['rgb']}: image is {rgb.shape}, earlier views are {image_shape}")
        depth = _load_image(folder, row["depth"], read_depth, f"view {i} depth") if row["depth"] else None
        if depth is not None and depth.shape != rgb.shape[:2]:
            raise MapFormatError(f"{folder / row['depth']}: depth is {depth.shape}, its rgb image is {rgb.shape[:2]}")
        views.append(MapView(rgb, depth, _parse(views_path, r, "sequence", row["sequence"], int),
                             _parse(views_path, r, "frame", row["frame"], int),
                             _parse(views_path, r, "timestamp_s", row["timestamp_s"], float),
                             _parse(views_path, r, "yaw", row["yaw"], float)))
        view_node[i] = node
    orphans = np.flatnonzero(np.bincount(view_node, minlength=n) == 0)
    if len(orphans):
        raise MapFormatError(f"{views_path}: nodes without any view: {orphans[:10].tolist()}")

    descriptors = _load_descriptors(folder, header.get("descriptors"), nv)
    camera = _load_camera(folder, header.get("camera"), image_shape)
    return TopoMap(poses, tuple(views), view_node, edges, descriptors, camera)


def _load_camera(folder: Path, meta: dict | None, image_shape: tuple[int, ...] | None) -> PinholeCamera | None:
    if meta is None:
        return None
    where = folder / "map.json"
    fields = [f.name for f in dataclasses.fields(PinholeCamera)]
    if not isinstance(meta, dict) or set(meta) != set(fields):
        raise MapFormatError(f"{where}: 'camera' must have exactly the fields {fields}, got {meta!r}")
    if not all(isinstance(meta[k], (int, float)) and np.isfinite(meta[k]) for k in fields):
        raise MapFormatError(f"{where}: 'camera' values must be finite numbers, got {meta!r}")
    try:
        camera = PinholeCamera(int(meta["width"]), int(meta["height"]), *(float(meta[k]) for k in fields[2:]))
    except ValueError as err:
        raise MapFormatError(f"{where}: 'camera': {err}") from None
    if image_shape is not None and (camera.height, camera.width) != tuple(image_shape[:2]):
        raise MapFormatError(f"{where}: 'camera' is {camera.width}×{camera.height}, the views are "
                             f"{image_shape[1]}×{image_shape[0]}")
    return camera


def _load_image(folder: Path, name: str, reader, what: str) -> np.ndarray:
    path = folder / name
    if Path(name).is_absolute() or not path.resolve().is_relative_to(folder.resolve()):
        raise MapFormatError(f"{folder / 'views.csv'}: {what} path {name!r} lies outside the map folder")
    if not path.is_file():
        raise MapFormatError(f"{path}: missing ({what})")
    try:
        return reader(path)
    except ValueError as err:
        raise MapFormatError(f"{path}: cannot be decoded ({what}): {str(err).removeprefix(f'{path}: ')}") from None


def _load_descriptors(folder: Path, meta: dict | None, num_views: int) -> DescriptorSet | None:
    if meta is None:
        return None
    json_path = folder / "map.json"
    if not isinstance(meta, dict) or not {"file", "backend", "dim"} <= set(meta):
        raise MapFormatError(f"{json_path}: 'descriptors' must have fields file, backend and dim")
    path = folder / str(meta["file"])
    if not path.is_file():
        raise MapFormatError(f"{path}: missing (descriptor array named in map.json)")
    try:
        vectors = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as err:
        raise MapFormatError(f"{path}: corrupt descriptor array ({err})") from None
    if vectors.shape != (num_views, meta["dim"]):
        raise MapFormatError(
            f"{path}: descriptor array has shape {vectors.shape}, expected ({num_views}, {meta['dim']})"
        )
    if vectors.dtype != np.float32:
        raise MapFormatError(f"{path}: descriptor array has dtype {vectors.dtype}, expected float32")
    if not np.isfinite(vectors).all():
        raise MapFormatError(f"{path}: descriptor array contains NaN or infinite values")
    return DescriptorSet(str(meta["backend"]), vectors)
