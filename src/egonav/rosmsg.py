"""ROS messages ↔ egonav values, in pure Python (no ROS install needed).

The functions read messages by their field names, which ``rclpy`` message objects and the message classes of
``rosbags`` (ROS 1 and ROS 2 layouts) share: ``sensor_msgs/Image``, ``sensor_msgs/CompressedImage``,
``sensor_msgs/CameraInfo``, ``nav_msgs/Odometry``, ``geometry_msgs/Transform(Stamped)``. The builders take
``types``, a function from a ROS type name (``"geometry_msgs/msg/Twist"``) to its message class, so the same
code makes ``rclpy`` messages in the ROS 2 node and ``rosbags`` messages in tests and recordings.

Conventions: times in seconds (float), colour as H×W×3 uint8 RGB, depth as H×W float32 planar metres with
NaN where invalid, planar poses as :class:`~egonav.geometry.Pose2D` (x, y in m, yaw in rad CCW, the yaw of
the quaternion's rotation about z; roll, pitch and z are dropped).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable

import numpy as np
from PIL import Image, UnidentifiedImageError

from egonav.geometry import PinholeCamera, Pose2D
from egonav.observation import Command
from egonav.topomap.io import depth_millimetres

__all__ = [
    "COLOUR_ENCODINGS",
    "DEPTH_ENCODINGS",
    "MessageError",
    "camera_info_message",
    "camera_info_to_camera",
    "command_to_twist",
    "compressed_is_depth",
    "compressed_to_depth",
    "compressed_to_rgb",
    "depth_to_image",
    "header_message",
    "holds_depth",
    "image_is_depth",
    "image_to_depth",
    "image_to_rgb",
    "message_depth",
    "message_rgb",
    "odometry_message",
    "odometry_to_pose",
    "rgb_to_image",
    "stamp_seconds",
    "transform_stamped_message",
    "transform_to_pose",
    "twist_to_command",
    "yaw_of_quaternion",
]

TypeLookup = Callable[[str], type]

# encoding → (channels, dtype, order of the colour channels in the buffer)
COLOUR_ENCODINGS = {"rgb8": (3, "RGB"), "bgr8": (3, "BGR"), "rgba8": (4, "RGBA"), "bgra8": (4, "BGRA"),
                    "mono8": (1, "L")}
DEPTH_ENCODINGS = {"16UC1": (np.uint16, 1e-3), "mono16": (np.uint16, 1e-3), "32FC1": (np.float32, 1.0)}
COMPRESSED_DEPTH_HEADER_BYTES = 12  # image_transport's compressedDepth: a 12-byte config before the PNG


class MessageError(ValueError):
    """A message egonav cannot turn into an image, camera, pose or command; the message says why."""


def stamp_seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` (or a ROS 1 time with the same fields) in seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _pixels(msg, dtype: np.dtype, channels: int) -> np.ndarray:
    """The H×W(×C) array of an uncompressed image, honouring ``step`` (row padding) and endianness."""
    dtype = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = msg.width * channels * dtype.itemsize
    if msg.step < row_bytes:
        raise MessageError(f"image step {msg.step} is smaller than a row of {msg.width} pixels of {msg.encoding} "
                           f"({row_bytes} bytes)")
    data = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes(), np.uint8)
    if data.size < msg.step * msg.height:
        raise MessageError(f"image data has {data.size} bytes, {msg.height} rows of step {msg.step} need "
                           f"{msg.step * msg.height}")
    rows = data[: msg.step * msg.height].reshape(msg.height, msg.step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).reshape(msg.height, msg.width, channels)
    return pixels.astype(dtype.newbyteorder("="), copy=False)


def image_is_depth(msg) -> bool:
    """Whether a ``sensor_msgs/Image`` holds depth (16UC1 / mono16 millimetres, 32FC1 metres)."""
    return msg.encoding in DEPTH_ENCODINGS


def image_to_rgb(msg) -> np.ndarray:
    """A colour ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) → H×W×3 uint8 RGB."""
    if msg.encoding not in COLOUR_ENCODINGS:
        raise MessageError(f"colour image encoding {msg.encoding!r} is not supported (supported: "
                           f"{', '.join(COLOUR_ENCODINGS)})")
    channels, order = COLOUR_ENCODINGS[msg.encoding]
    pixels = _pixels(msg, np.uint8, channels)
    if order == "L":
        return np.repeat(pixels, 3, axis=2)
    index = [order.index(c) for c in "RGB"]
    return np.ascontiguousarray(pixels[:, :, index])


def _depth_metres(raw: np.ndarray, scale: float) -> np.ndarray:
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return depth


def image_to_depth(msg) -> np.ndarray:
    """A depth ``sensor_msgs/Image`` → H×W float32 metres (16UC1 and mono16 are millimetres, 32FC1 metres;
    0, negative, NaN and inf readings become NaN)."""
    if msg.encoding not in DEPTH_ENCODINGS:
        raise MessageError(f"depth image encoding {msg.encoding!r} is not supported (supported: "
                           f"{', '.join(DEPTH_ENCODINGS)})")
    dtype, scale = DEPTH_ENCODINGS[msg.encoding]
    return _depth_metres(_pixels(msg, dtype, 1)[:, :, 0], scale)


def _decode(data: bytes, what: str) -> Image.Image:
    try:
        img = Image.open(io.BytesIO(data))
        img.load()
        return img
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise MessageError(f"{what}: the compressed image cannot be decoded ({err})") from None


def compressed_is_depth(msg) -> bool:
    """Whether a ``sensor_msgs/CompressedImage`` holds depth (image_transport's ``compressedDepth``)."""
    return "compresseddepth" in msg.format.lower().replace(" ", "")


def compressed_to_rgb(msg) -> np.ndarray:
    """A colour ``sensor_msgs/CompressedImage`` (JPEG or PNG) → H×W×3 uint8 RGB."""
    return np.asarray(_decode(bytes(msg.data), f"format {msg.format!r}").convert("RGB"), dtype=np.uint8)


def compressed_to_depth(msg) -> np.ndarray:
    """A ``compressedDepth`` ``sensor_msgs/CompressedImage`` (PNG of 16-bit millimetres after a 12-byte header,
    as image_transport writes it) → H×W float32 metres, NaN invalid."""
    data = bytes(msg.data)
    if not data.startswith(b"\x89PNG"):
        data = data[COMPRESSED_DEPTH_HEADER_BYTES:]
    img = _decode(data, f"format {msg.format!r}")
    raw = np.asarray(img)
    if raw.ndim != 2 or raw.dtype not in (np.uint16, np.int32, np.uint32):
        raise MessageError(f"format {msg.format!r}: compressed depth must be a 16-bit PNG of millimetres, got mode "
                           f"{img.mode} (RVL and 32-bit float compressedDepth are not supported)")
    return _depth_metres(raw, 1e-3)


def _compressed(msg) -> bool:
    """Whether an image message is a ``sensor_msgs/CompressedImage`` (it has ``format``; ``Image`` has ``encoding``)."""
    return hasattr(msg, "format")


def holds_depth(msg) -> bool:
    """Whether an ``Image`` or ``CompressedImage`` message holds depth."""
    return compressed_is_depth(msg) if _compressed(msg) else image_is_depth(msg)


def message_rgb(msg) -> np.ndarray:
    """A colour ``Image`` or ``CompressedImage`` → H×W×3 uint8 RGB."""
    return compressed_to_rgb(msg) if _compressed(msg) else image_to_rgb(msg)


def message_depth(msg) -> np.ndarray:
    """A depth ``Image`` or ``compressedDepth`` ``CompressedImage`` → H×W float32 metres, NaN invalid."""
    if _compressed(msg):
        if not compressed_is_depth(msg):
            raise MessageError(f"a compressed image of format {msg.format!r} is not compressedDepth")
        return compressed_to_depth(msg)
    return image_to_depth(msg)


def camera_info_to_camera(msg) -> PinholeCamera:
    """``sensor_msgs/CameraInfo`` → intrinsics (``k`` in ROS 2, ``K`` in ROS 1: row-major 3×3)."""
    k = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=float).reshape(-1)
    if k.size != 9 or not np.isfinite(k).all() or k[0] <= 0 or k[4] <= 0:
        raise MessageError(f"camera info has no usable intrinsic matrix K: {k.tolist()}")
    binning_x, binning_y = max(int(msg.binning_x), 1), max(int(msg.binning_y), 1)
    return PinholeCamera(int(msg.width) // binning_x, int(msg.height) // binning_y, k[0] / binning_x,
                         k[4] / binning_y, k[2] / binning_x, k[5] / binning_y)


def yaw_of_quaternion(q) -> float:
    """The rotation about z (rad) of a ``geometry_msgs/Quaternion`` (x, y, z, w), normalised first."""
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not norm > 0 or not math.isfinite(norm):
        raise MessageError(f"quaternion ({q.x}, {q.y}, {q.z}, {q.w}) has no direction")
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _planar(position, orientation) -> Pose2D:
    if not (math.isfinite(position.x) and math.isfinite(position.y)):
        raise MessageError(f"position ({position.x}, {position.y}) is not finite")
    return Pose2D(float(position.x), float(position.y), yaw_of_quaternion(orientation))


def odometry_to_pose(msg) -> tuple[float, Pose2D]:
    """``nav_msgs/Odometry`` → (stamp in s, planar pose of ``child_frame_id`` in ``header.frame_id``)."""
    return stamp_seconds(msg.header.stamp), _planar(msg.pose.pose.position, msg.pose.pose.orientation)


def transform_to_pose(transform) -> Pose2D:
    """``geometry_msgs/Transform`` → the planar pose of the child frame in the parent frame."""
    return _planar(transform.translation, transform.rotation)


def twist_to_command(msg) -> Command:
    """``geometry_msgs/Twist`` → forward speed (linear.x) and yaw rate (angular.z)."""
    return Command(float(msg.linear.x), float(msg.angular.z))


# ------------------------------------------------------------------------------------------ builders
def _time(types: TypeLookup, stamp_s: float):
    sec = math.floor(stamp_s)
    return types("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=min(int(round((stamp_s - sec) * 1e9)), 999_999_999))


def header_message(types: TypeLookup, stamp_s: float, frame_id: str):
    """``std_msgs/Header`` (with ``seq`` = 0 where the layout is ROS 1's)."""
    cls = types("std_msgs/msg/Header")
    extra = {"seq": 0} if "seq" in getattr(cls, "__dataclass_fields__", {}) else {}
    return cls(stamp=_time(types, stamp_s), frame_id=frame_id, **extra)


def rgb_to_image(types: TypeLookup, rgb: np.ndarray, stamp_s: float, frame_id: str):
    """H×W×3 uint8 RGB → ``sensor_msgs/Image`` (rgb8)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be H×W×3 uint8, got {rgb.shape} {rgb.dtype}")
    h, w = rgb.shape[:2]
    return types("sensor_msgs/msg/Image")(header=header_message(types, stamp_s, frame_id), height=h, width=w,
                                          encoding="rgb8", is_bigendian=0, step=3 * w,
                                          data=np.ascontiguousarray(rgb).reshape(-1))


def depth_to_image(types: TypeLookup, depth: np.ndarray, stamp_s: float, frame_id: str, encoding: str = "16UC1"):
    """H×W float metres (NaN invalid) → ``sensor_msgs/Image`` in 16UC1 millimetres (0 invalid) or 32FC1 metres."""
    if depth.ndim != 2:
        raise ValueError(f"depth must be H×W, got {depth.shape}")
    if encoding == "16UC1":
        raw = depth_millimetres(depth).astype("<u2")
    elif encoding == "32FC1":
        raw = depth.astype("<f4")
    else:
        raise ValueError(f"depth encoding must be 16UC1 or 32FC1, got {encoding!r}")
    h, w = depth.shape
    return types("sensor_msgs/msg/Image")(header=header_message(types, stamp_s, frame_id), height=h, width=w,
                                          encoding=encoding, is_bigendian=0, step=w * raw.itemsize,
                                          data=raw.reshape(-1).view(np.uint8))


def camera_info_message(types: TypeLookup, camera: PinholeCamera, stamp_s: float, frame_id: str):
    """Intrinsics → ``sensor_msgs/CameraInfo`` (no distortion, ``plumb_bob``), in the layout ``types`` has."""
    cls = types("sensor_msgs/msg/CameraInfo")
    k = np.array([camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0])
    p = np.array([camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    upper = "K" in getattr(cls, "__dataclass_fields__", {})  # ROS 1 names the matrices in capitals
    matrices = {"d": np.zeros(5), "k": k, "r": np.eye(3).reshape(-1), "p": p}
    roi = types("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return cls(header=header_message(types, stamp_s, frame_id), height=camera.height, width=camera.width,
               distortion_model="plumb_bob", binning_x=0, binning_y=0, roi=roi,
               **{(name.upper() if upper else name): value for name, value in matrices.items()})


def _pose_fields(types: TypeLookup, pose: Pose2D) -> tuple:
    q = types("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(pose.yaw / 2.0), w=math.cos(pose.yaw / 2.0))
    return q, (float(pose.x), float(pose.y), 0.0)


def odometry_message(types: TypeLookup, pose: Pose2D, stamp_s: float, frame_id: str = "odom",
                     child_frame_id: str = "base_link"):
    """A planar pose → ``nav_msgs/Odometry`` (zero twist and covariances)."""
    q, (x, y, z) = _pose_fields(types, pose)
    point = types("geometry_msgs/msg/Point")(x=x, y=y, z=z)
    pose_msg = types("geometry_msgs/msg/Pose")(position=point, orientation=q)
    vector = types("geometry_msgs/msg/Vector3")
    twist = types("geometry_msgs/msg/Twist")(linear=vector(x=0.0, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0))
    return types("nav_msgs/msg/Odometry")(
        header=header_message(types, stamp_s, frame_id), child_frame_id=child_frame_id,
        pose=types("geometry_msgs/msg/PoseWithCovariance")(pose=pose_msg, covariance=np.zeros(36)),
        twist=types("geometry_msgs/msg/TwistWithCovariance")(twist=twist, covariance=np.zeros(36)),
    )


def transform_stamped_message(types: TypeLookup, pose: Pose2D, stamp_s: float, frame_id: str, child_frame_id: str):
    """The planar pose of ``child_frame_id`` in ``frame_id`` → ``geometry_msgs/TransformStamped``."""
    q, (x, y, z) = _pose_fields(types, pose)
    transform = types("geometry_msgs/msg/Transform")(translation=types("geometry_msgs/msg/Vector3")(x=x, y=y, z=z),
                                                     rotation=q)
    return types("geometry_msgs/msg/TransformStamped")(header=header_message(types, stamp_s, frame_id),
                                                       child_frame_id=child_frame_id, transform=transform)


def command_to_twist(types: TypeLookup, command: Command):
    """A command → ``geometry_msgs/Twist`` (linear.x = v, angular.z = ω; the rest zero)."""
    vector = types("geometry_msgs/msg/Vector3")
    return types("geometry_msgs/msg/Twist")(linear=vector(x=float(command.v_mps), y=0.0, z=0.0),
                                            angular=vector(x=0.0, y=0.0, z=float(command.omega_radps)))
