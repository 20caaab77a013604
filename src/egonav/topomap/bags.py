"""Reading a robot's recording from a ROS bag: ROS 1 ``.bag``, ROS 2 sqlite (``.db3``) and MCAP.

Read with ``rosbags`` (pure Python, ``pip install 'egonav[ros]'``; no ROS install). A recording is

* a colour topic: ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) or ``sensor_msgs/CompressedImage``
  (JPEG, PNG);
* optionally a depth topic registered to the colour camera (same size): ``sensor_msgs/Image`` (16UC1 / mono16
  millimetres, 32FC1 metres) or a ``compressedDepth`` ``sensor_msgs/CompressedImage``; each colour frame takes
  the depth frame nearest in time within ``depth_tolerance_s`` (colour frames without one are counted and
  skipped);
* optionally ``sensor_msgs/CameraInfo``: the intrinsics, stored in the map;
* poses: ``nav_msgs/Odometry`` (the pose of its child frame), or TF (``tf2_msgs/TFMessage`` on ``/tf`` and
  ``/tf_static``) between ``pose_frame`` and ``base_frame`` composed over any chain of frames; the pose of a
  colour frame is interpolated at its stamp (linear in position and yaw; planar: z, roll and pitch are
  dropped); frames outside the span of the poses are counted and skipped.

Times are header stamps (the bag's receive time where a header stamp is zero). Topics are detected when one
of a kind is unambiguous, else the error names the candidates and the flag that chooses. Frames are yielded
in time order as the bag is read, images decoded only for the frames a map keeps: memory stays flat in the
length of the recording.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import os
import shutil
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from egonav.geometry import PinholeCamera, Pose2D
from egonav.rosmsg import (
    MessageError,
    camera_info_to_camera,
    holds_depth,
    message_depth,
    message_rgb,
    odometry_to_pose,
    stamp_seconds,
    transform_to_pose,
)
from egonav.sync import Match, NearestSync
from egonav.topomap.build import MapBuildConfig, build_topomap
from egonav.topomap.graph import TopoMap
from egonav.topomap.io import depth_millimetres

__all__ = ["BagError", "BagFrame", "BagRecording", "BagStats", "BagTopics", "build_map_from_bags", "open_bag",
           "write_bag"]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
DEFAULT_DEPTH_TOLERANCE_S = 0.02  # half a frame at 25 Hz
DEFAULT_POSE_TOLERANCE_S = 0.1  # a frame this far beyond the first or last pose still takes the nearest
COMPRESSED_DEPTH_HEADER = bytes(12)  # image_transport's compressedDepth config (format, depth quantisation): zeros
REORDER_WINDOW_S = 1.0  # a colour frame with no depth after it while the bag moved on this far has none


class BagError(ValueError):
    """A bag that cannot become a map: unreadable, topics missing or ambiguous, messages malformed."""


@dataclass(frozen=True)
class BagTopics:
    """The topics a recording is read from (``depth``, ``camera_info``: None when absent; poses from
    ``odometry``, or from TF between ``pose_frame`` and ``base_frame`` when ``odometry`` is None)."""

    colour: str
    depth: str | None
    camera_info: str | None
    odometry: str | None
    pose_frame: str = ""
    base_frame: str = ""

    @property
    def pose_source(self) -> str:
        return self.odometry or f"TF {self.pose_frame} → {self.base_frame}"


@dataclass
class BagStats:
    """What reading a bag found: colour frames, how many became map frames, and why the others did not."""

    colour_frames: int = 0
    frames: int = 0
    without_depth: int = 0
    without_pose: int = 0

    def summary(self) -> str:
        return (f"{self.frames} of {self.colour_frames} colour frames used ({self.without_depth} without depth "
                f"within the tolerance, {self.without_pose} outside the poses' time span)")


@dataclass(frozen=True, eq=False)
class BagFrame:
    """One colour frame of a bag with its matched depth and interpolated pose (x, y, yaw; m, rad); ``rgb``
    and ``depth`` decode their messages on access (the :class:`~egonav.topomap.build.Frame` protocol)."""

    colour_msg: object
    depth_msg: object | None
    pose: tuple[float, float, float]
    timestamp_s: float

    @property
    def rgb(self) -> np.ndarray:
        return message_rgb(self.colour_msg)

    @property
    def depth(self) -> np.ndarray | None:
        return None if self.depth_msg is None else message_depth(self.depth_msg)


def _resolve_path(path: Path) -> Path:
    """The path rosbags opens: a ``.bag`` file, or a ROS 2 bag folder (given itself or one of its files)."""
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_file() and path.suffix == ".bag":
        return path
    folder = path if path.is_dir() else path.parent
    if (folder / "metadata.yaml").is_file():
        return folder
    if path.is_file() and path.suffix in (".db3", ".mcap"):
        raise BagError(f"{path}: a ROS 2 bag file needs the metadata.yaml of its bag folder beside it "
                       f"(`ros2 bag reindex {folder}` writes one)")
    raise BagError(f"{path}: not a ROS bag (a ROS 1 .bag file, or a ROS 2 bag folder with metadata.yaml)")


@dataclass
class BagRecording:
    """An open bag and the topics chosen; iterate :meth:`frames` once. Use as a context manager."""

    path: Path
    topics: BagTopics
    camera: PinholeCamera | None
    colour_count: int
    depth_tolerance_s: float
    pose_tolerance_s: float
    reader: object = field(repr=False)
    stats: BagStats = field(default_factory=BagStats)

    def __enter__(self) -> BagRecording:
        return self

    def __exit__(self, *exc) -> None:
        self.reader.close()

    def _connections(self, *topics: str | None) -> list:
        return [c for c in self.reader.connections if c.topic in topics]

    def _messages(self, *topics: str | None) -> Iterator[tuple[str, float, object]]:
        """(topic, stamp s, message) of the topics in the bag's order; the receive time where a stamp is zero."""
        for connection, log_time_ns, raw in self.reader.messages(connections=self._connections(*topics)):
            try:
                msg = self.reader.deserialize(raw, connection.msgtype)
            except Exception as err:  # rosbags raises several types for a corrupt message
                raise BagError(f"{self.path}: topic {connection.topic}: a message cannot be read ({err})") from None
            header = getattr(msg, "header", None)
            stamp = stamp_seconds(header.stamp) if header is not None else 0.0
            yield connection.topic, (stamp if stamp > 0 else log_time_ns * 1e-9), msg

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(T,) stamps (s) and (T, 3) planar poses of the base, sorted by time, from odometry or TF."""
        if self.topics.odometry is not None:
            samples = []
            for _, _, msg in self._messages(self.topics.odometry):
                try:
                    stamp, pose = odometry_to_pose(msg)
                except MessageError as err:
                    raise BagError(f"{self.path}: topic {self.topics.odometry}: {err}") from None
                samples.append((stamp, pose))
        else:
            samples = _tf_poses(self, self.topics.pose_frame, self.topics.base_frame)
        if not samples:
            raise BagError(f"{self.path}: no poses on {self.topics.pose_source}")
        return _series(samples)

    def frames(self) -> Iterator[BagFrame]:
        """Colour frames with depth and pose, in time order (``stats`` counts them as they go)."""
        times, poses = self.poses()
        sync = NearestSync(["depth"] if self.topics.depth is not None else [], self.depth_tolerance_s,
                           patience_s=REORDER_WINDOW_S, max_pending=10**9)
        for topic, stamp, msg in self._messages(self.topics.colour, self.topics.depth):
            if topic == self.topics.colour:
                self.stats.colour_frames += 1
                matches = sync.add_reference(stamp, msg)
            else:
                matches = sync.add("depth", stamp, msg)
            yield from self._frames(matches, sync, times, poses)
        yield from self._frames(sync.flush(), sync, times, poses)

    def _frames(self, matches: list[Match], sync: NearestSync, times: np.ndarray, poses: np.ndarray) -> Iterator[BagFrame]:
        self.stats.without_depth = sync.dropped.get("depth", 0)
        for match in matches:
            pose = _interpolate(times, poses, match.stamp_s, self.pose_tolerance_s)
            if pose is None:
                self.stats.without_pose += 1
                continue
            self.stats.frames += 1
            yield BagFrame(match.message, match.partners.get("depth"), pose, match.stamp_s)


def _interpolate(times: np.ndarray, poses: np.ndarray, stamp: float, tolerance: float):
    """The pose at ``stamp`` (linear between the samples around it; the end sample within ``tolerance``
    beyond the span), or None outside."""
    if stamp < times[0] - tolerance or stamp > times[-1] + tolerance:
        return None
    x, y, yaw = (float(np.interp(stamp, times, poses[:, k])) for k in range(3))
    return x, y, math.atan2(math.sin(yaw), math.cos(yaw))


def _tf_poses(recording: BagRecording, pose_frame: str, base_frame: str) -> list[tuple[float, Pose2D]]:
    """Samples (t, pose) of ``base_frame`` in ``pose_frame``, at the stamps of the chain's moving link,
    composed from the TF tree (static links once, moving links interpolated at those stamps)."""
    links: dict[tuple[str, str], list[tuple[float, Pose2D]]] = {}
    static: set[tuple[str, str]] = set()
    for topic in ("/tf", "/tf_static"):
        for _, _, msg in recording._messages(topic):
            for t in msg.transforms:
                key = (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"))
                try:
                    pose = transform_to_pose(t.transform)
                except MessageError as err:
                    raise BagError(f"{recording.path}: {topic} {key[0]} → {key[1]}: {err}") from None
                links.setdefault(key, []).append((stamp_seconds(t.header.stamp), pose))
                if topic == "/tf_static":
                    static.add(key)
    chain = _chain(links, pose_frame, base_frame)
    if chain is None:
        known = sorted({f for key in links for f in key})
        raise BagError(f"{recording.path}: TF has no chain of frames from {pose_frame!r} to {base_frame!r} "
                       f"(frames in the bag: {known})")
    moving = [key for key, _ in chain if key not in static]
    if not moving:
        stamps = [links[chain[0][0]][0][0]]
    else:
        stamps = sorted({s for s, _ in links[moving[0]]})
    series = {key: _series(links[key]) for key, _ in chain}
    samples = []
    for stamp in stamps:
        pose = Pose2D.identity()
        for key, forward in chain:
            link = _interpolate(*series[key], stamp, 0.0) if key not in static else tuple(series[key][1][0])
            if link is None:
                break
            step = Pose2D(*link)
            pose = pose @ (step if forward else step.inverse())
        else:
            samples.append((stamp, pose))
    return samples


def _series(samples: list[tuple[float, Pose2D]]) -> tuple[np.ndarray, np.ndarray]:
    """(T,) stamps and (T, 3) poses (x, y, unwrapped yaw) of (stamp, pose) samples, in time order."""
    ordered = sorted(samples, key=lambda s: s[0])
    table = np.array([[p.x, p.y, p.yaw] for _, p in ordered])
    table[:, 2] = np.unwrap(table[:, 2])
    return np.array([s for s, _ in ordered]), table


def _chain(links: dict, start: str, goal: str) -> list[tuple[tuple[str, str], bool]] | None:
    """The TF links from ``start`` to ``goal`` (breadth-first), each with whether it is walked parent → child."""
    neighbours: dict[str, list[tuple[str, tuple[str, str], bool]]] = {}
    for parent, child in links:
        neighbours.setdefault(parent, []).append((child, (parent, child), True))
        neighbours.setdefault(child, []).append((parent, (parent, child), False))
    previous: dict[str, tuple[str, tuple[str, str], bool] | None] = {start: None}
    queue = deque([start])
    while queue:
        frame = queue.popleft()
        if frame == goal:
            path = []
            while previous[frame] is not None:
                before, key, forward = previous[frame]
                path.append((key, forward))
                frame = before
            return path[::-1]
        for nxt, key, forward in neighbours.get(frame, []):
            if nxt not in previous:
                previous[nxt] = (frame, key, forward)
                queue.append(nxt)
    return None


def _first_message(reader, connection):
    for conn, _, raw in reader.messages(connections=[connection]):
        return reader.deserialize(raw, conn.msgtype)
    return None


def _choose(kind: str, candidates: list[str], given: str | None, flag: str, path: Path, *, required: bool) -> str | None:
    if given is not None:
        if given not in candidates:
            raise BagError(f"{path}: {flag} {given}: no {kind} topic of that name (candidates: {candidates or 'none'})")
        return given
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        if required:
            raise BagError(f"{path}: no {kind} topic in the bag")
        return None
    raise BagError(f"{path}: {len(candidates)} {kind} topics, choose one with {flag}: {', '.join(candidates)}")


def open_bag(path: str | Path, *, colour: str | None = None, depth: str | None = None,
             camera_info: str | None = None, odometry: str | None = None, pose_frame: str | None = None,
             base_frame: str | None = None, depth_tolerance_s: float = DEFAULT_DEPTH_TOLERANCE_S,
             pose_tolerance_s: float = DEFAULT_POSE_TOLERANCE_S, no_depth: bool = False) -> BagRecording:
    """Open a bag and choose its topics (given ones checked, the others detected when unambiguous).

    Poses come from TF when ``pose_frame`` and ``base_frame`` are given, else from the odometry topic.
    ``no_depth``: build without depth even if the bag has a depth topic.

    Raises:
        BagError: the bag cannot be read; a topic is missing, of the wrong type, or ambiguous (naming the
            candidates and the flag that chooses); camera info of another size than the images.
        ImportError: rosbags is not installed (naming the extra to install).
    """
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise ImportError("reading ROS bags needs rosbags: pip install 'egonav[ros]'") from None
    path = Path(path)
    reader = AnyReader([_resolve_path(path)])
    try:
        reader.open()
    except Exception as err:  # rosbags' reader errors have no common base
        raise BagError(f"{path}: cannot be read as a ROS bag ({err})") from None
    try:
        return _choose_topics(reader, path, colour, depth, camera_info, odometry, pose_frame, base_frame,
                              depth_tolerance_s, pose_tolerance_s, no_depth)
    except BaseException:
        reader.close()
        raise


def _choose_topics(reader, path, colour, depth, camera_info, odometry, pose_frame, base_frame, depth_tolerance_s,
                   pose_tolerance_s, no_depth) -> BagRecording:
    by_type: dict[str, list] = {}
    for connection in reader.connections:
        by_type.setdefault(connection.msgtype, []).append(connection)
    colour_topics, depth_topics = [], []
    for connection in by_type.get(IMAGE, []) + by_type.get(COMPRESSED, []):
        first = _first_message(reader, connection)
        if first is not None:
            (depth_topics if holds_depth(first) else colour_topics).append(connection.topic)
    colour_topic = _choose("colour image", colour_topics, colour, "--colour-topic", path, required=True)
    depth_topic = None if no_depth else _choose("depth image", depth_topics, depth, "--depth-topic", path,
                                                required=False)
    info_topics = sorted({c.topic for c in by_type.get(CAMERA_INFO, [])})
    namespace = colour_topic.rsplit("/", 1)[0]
    if camera_info is None and len(info_topics) > 1:  # the info beside the colour image, as drivers publish it
        info_topics = [t for t in info_topics if t.rsplit("/", 1)[0] == namespace] or info_topics
    info_topic = _choose("camera info", info_topics, camera_info, "--camera-info-topic", path, required=False)
    use_tf = pose_frame is not None or base_frame is not None
    if use_tf:
        if not (pose_frame and base_frame):
            raise BagError(f"{path}: poses from TF need both --pose-frame and --base-frame")
        if TF not in by_type:
            raise BagError(f"{path}: --pose-frame/--base-frame given, but the bag has no TF messages")
        odometry_topic = None
    else:
        odometry_topics = sorted({c.topic for c in by_type.get(ODOMETRY, [])})
        if not odometry_topics and odometry is None:
            raise BagError(f"{path}: no nav_msgs/Odometry topic; give the TF frames of the poses with "
                           "--pose-frame and --base-frame")
        odometry_topic = _choose("odometry", odometry_topics, odometry, "--odometry-topic", path, required=True)
    camera = None
    if info_topic is not None:
        info = _first_message(reader, next(c for c in by_type[CAMERA_INFO] if c.topic == info_topic))
        try:
            camera = camera_info_to_camera(info)
        except MessageError as err:
            raise BagError(f"{path}: topic {info_topic}: {err}") from None
    first_colour = _first_message(reader, next(c for c in reader.connections if c.topic == colour_topic))
    try:
        height, width = message_rgb(first_colour).shape[:2]
    except MessageError as err:
        raise BagError(f"{path}: topic {colour_topic}: {err}") from None
    if camera is not None and (camera.width, camera.height) != (width, height):
        raise BagError(f"{path}: camera info {info_topic} is {camera.width}×{camera.height}, the images of "
                       f"{colour_topic} are {width}×{height}")
    if depth_topic is not None:
        first_depth = _first_message(reader, next(c for c in reader.connections if c.topic == depth_topic))
        depth_shape = message_depth(first_depth).shape
        if depth_shape != (height, width):
            raise BagError(f"{path}: depth {depth_topic} is {depth_shape[1]}×{depth_shape[0]}, colour {colour_topic} is "
                           f"{width}×{height}: the depth must be registered to the colour camera (an aligned "
                           "depth topic), or build without it (--no-depth)")
    count = sum(c.msgcount for c in reader.connections if c.topic == colour_topic)
    topics = BagTopics(colour_topic, depth_topic, info_topic, odometry_topic, pose_frame or "", base_frame or "")
    return BagRecording(path, topics, camera, count, depth_tolerance_s, pose_tolerance_s, reader)


def build_map_from_bags(paths, config: MapBuildConfig | None = None, *, progress=None,
                        **bag_options) -> tuple[TopoMap, list[BagRecording]]:
    """A map from one or more bags (one drive each, in the order given; ``bag_options`` as :func:`open_bag`).

    ``progress``: a tqdm-like bar whose total is set to the bags' colour frames and advanced per frame read.
    Returns the map (with the camera's intrinsics where the bags have camera info) and the closed
    recordings, whose ``stats`` say how many frames were used and why the others were not.

    Raises:
        BagError: as :func:`open_bag`, or bags recorded with different cameras.
    """
    with contextlib.ExitStack() as stack:
        recordings = [stack.enter_context(open_bag(path, **bag_options)) for path in paths]
        cameras = {r.camera for r in recordings if r.camera is not None}
        if len(cameras) > 1:
            raise BagError(f"the bags were recorded with different cameras: {sorted(map(str, cameras))}")
        if progress is not None:
            progress.total = sum(r.colour_count for r in recordings)

        def counted(frames: Iterator[BagFrame]) -> Iterator[BagFrame]:
            for frame in frames:
                yield frame
                if progress is not None:
                    progress.update(1)

        topomap = build_topomap((counted(r.frames()) for r in recordings), config, camera=next(iter(cameras), None))
    return topomap, recordings


# ------------------------------------------------------------------------------------------ writing
STORAGES = ("ros1", "sqlite3", "mcap")
POSE_SOURCES = ("odometry", "tf")
COLOUR_TOPIC = "/camera/color/image_raw"
DEPTH_TOPIC = "/camera/aligned_depth_to_color/image_raw"
INFO_TOPIC = "/camera/color/camera_info"
ODOMETRY_TOPIC = "/odom"


def _typestore(storage: str):
    """rosbags' message types of ROS 1 Noetic (with tf2_msgs/TFMessage, which its store lacks) or ROS 2 Humble."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if storage != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    typestore = get_typestore(Stores.ROS1_NOETIC)
    typestore.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
    return typestore


def _compressed(types, data: bytes, fmt: str, stamp_s: float, frame_id: str):
    from egonav.rosmsg import header_message

    return types(COMPRESSED)(header=header_message(types, stamp_s, frame_id), format=fmt,
                             data=np.frombuffer(data, np.uint8))


def _encoded(image, fmt: str, **options) -> bytes:
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format=fmt, **options)
    return buffer.getvalue()


def _pose_messages(types, frames, pose_source: str, per_frame: int) -> list[tuple[float, str, str, object]]:
    """(stamp, topic, type, message) of the poses: ``per_frame`` samples per frame interval, linear between the
    frames' poses, as odometry or as TF ``map → odom → base_link`` (the map frame offset, published once)."""
    from egonav.rosmsg import odometry_message, transform_stamped_message

    times = np.array([f.timestamp_s for f in frames], dtype=float)
    table = np.array([f.pose for f in frames], dtype=float)
    table[:, 2] = np.unwrap(table[:, 2])
    stamps = np.concatenate([times[k] + (times[k + 1] - times[k]) * np.arange(per_frame) / per_frame
                             for k in range(len(frames) - 1)] + [times[-1:]])
    offset = Pose2D(1.5, -0.5, 0.3)
    out = [] if pose_source == "odometry" else [(times[0], "/tf_static", TF, types(TF)(transforms=[
        transform_stamped_message(types, offset, times[0], "map", "odom")]))]
    for stamp in stamps:
        pose = Pose2D(*(float(np.interp(stamp, times, table[:, c])) for c in range(3)))
        if pose_source == "odometry":
            out.append((stamp, ODOMETRY_TOPIC, ODOMETRY, odometry_message(types, pose, stamp)))
        else:
            out.append((stamp, "/tf", TF, types(TF)(transforms=[
                transform_stamped_message(types, offset.inverse() @ pose, stamp, "odom", "base_link")])))
    return out


def _image_messages(types, frame, camera: PinholeCamera, compressed: bool, depth_encoding: str,
                    depth_delay_s: float) -> list[tuple[float, str, str, object]]:
    """(stamp, topic, type, message) of one frame: camera info, colour and (``depth_delay_s`` later) depth."""
    from egonav.rosmsg import camera_info_message, depth_to_image, rgb_to_image

    stamp, optical = float(frame.timestamp_s), "camera_color_optical_frame"
    out = [(stamp, INFO_TOPIC, CAMERA_INFO, camera_info_message(types, camera, stamp, optical))]
    if compressed:
        jpeg = _encoded(frame.rgb, "JPEG", quality=90)
        out.append((stamp, COLOUR_TOPIC + "/compressed", COMPRESSED,
                    _compressed(types, jpeg, "rgb8; jpeg compressed bgr8", stamp, optical)))
    else:
        out.append((stamp, COLOUR_TOPIC, IMAGE, rgb_to_image(types, frame.rgb, stamp, optical)))
    if frame.depth is not None:
        late = stamp + depth_delay_s
        if compressed:
            png = COMPRESSED_DEPTH_HEADER + _encoded(depth_millimetres(frame.depth), "PNG")
            out.append((late, DEPTH_TOPIC + "/compressedDepth", COMPRESSED,
                        _compressed(types, png, "16UC1; compressedDepth png", late, optical)))
        else:
            out.append((late, DEPTH_TOPIC, IMAGE, depth_to_image(types, frame.depth, late, optical, depth_encoding)))
    return out


def _sorted_within(messages, window_s: float):
    """(stamp, …) items that are in time order except for stamps up to ``window_s`` late, in time order."""
    pending: list = []
    for item in messages:
        heapq.heappush(pending, (item[0], id(item), item))
        while pending and pending[0][0] < item[0] - window_s:
            yield heapq.heappop(pending)[2]
    while pending:
        yield heapq.heappop(pending)[2]


def write_bag(path: str | Path, frames, camera: PinholeCamera, *, storage: str = "ros1",
              pose_source: str = "odometry", compressed: bool = False, depth_encoding: str = "16UC1",
              odometry_per_frame: int = 4, depth_delay_s: float = 0.005) -> Path:
    """Write frames (``rgb``, ``depth``, ``pose``, ``timestamp_s``; one drive) as a ROS bag a robot would record.

    ``storage``: ``ros1`` (a ``.bag`` file), ``sqlite3`` or ``mcap`` (ROS 2 bag folders). Colour as rgb8 on
    ``/camera/color/image_raw`` (``compressed``: JPEG on ``…/compressed``), depth registered to it as
    ``depth_encoding`` (16UC1 mm or 32FC1 m; ``compressed``: compressedDepth PNG) stamped ``depth_delay_s``
    after the colour, camera info with every frame, and poses as ``nav_msgs/Odometry`` on ``/odom`` or as
    TF ``map → odom → base_link`` (``pose_source``), ``odometry_per_frame`` samples per frame interval,
    linear between the frames' poses; messages in time order. Written beside the target and moved into
    place when complete.

    Raises:
        ValueError: an unknown storage, pose source or encoding; fewer than two frames.
        FileExistsError: ``path`` exists.
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    from egonav.files import temporary_name

    if storage not in STORAGES or pose_source not in POSE_SOURCES:
        raise ValueError(f"storage must be one of {STORAGES} and pose_source one of {POSE_SOURCES}, "
                         f"got {storage!r}, {pose_source!r}")
    frames = list(frames)
    if len(frames) < 2:
        raise ValueError("a bag needs at least two frames")
    target = Path(path)
    if target.exists():
        raise FileExistsError(f"{target} exists; a bag is never overwritten")
    typestore = _typestore(storage)
    types = typestore.types.__getitem__
    serialise = typestore.serialize_ros1 if storage == "ros1" else typestore.serialize_cdr
    images = (m for frame in frames for m in _image_messages(types, frame, camera, compressed, depth_encoding,
                                                               depth_delay_s))  # made as they are written
    messages = heapq.merge(_pose_messages(types, frames, pose_source, odometry_per_frame),
                           _sorted_within(images, window_s=abs(depth_delay_s)), key=lambda m: m[0])
    staging_dir = target.with_name(temporary_name(f".{target.name}.writing-"))
    staging_dir.mkdir(parents=True)
    staging = staging_dir / target.name  # the bag's own files are named after it
    try:
        writer = Writer1(staging) if storage == "ros1" else Writer2(
            staging, version=9, storage_plugin=StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP)
        with writer:
            connections = {}
            for stamp, topic, msgtype, msg in messages:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore)
                writer.write(connections[topic], int(round(stamp * 1e9)), serialise(msg, msgtype))
        os.replace(staging, target)
    finally:
        shutil.rmtree(staging_dir, ignore_errors=True)
    return target
