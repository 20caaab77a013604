"""The ROS message conversion layer, on rosbags' message classes and CDR / ROS 1 serialisation."""

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from egonav.geometry import PinholeCamera, Pose2D  # noqa: E402
from egonav.observation import Command  # noqa: E402
from egonav.rosmsg import (  # noqa: E402
    MessageError,
    camera_info_message,
    camera_info_to_camera,
    command_to_twist,
    compressed_to_depth,
    depth_to_image,
    image_to_depth,
    image_to_rgb,
    odometry_message,
    odometry_to_pose,
    rgb_to_image,
    stamp_seconds,
    twist_to_command,
    yaw_of_quaternion,
)

ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)


def ros2(name):
    return ROS2.types[name]


def ros1(name):
    return ROS1.types[name]


def raw_image(encoding, height, width, step, data, bigendian=0):
    header = ROS2.types["std_msgs/msg/Header"](stamp=ROS2.types["builtin_interfaces/msg/Time"](sec=3, nanosec=5),
                                               frame_id="cam")
    return ros2("sensor_msgs/msg/Image")(header=header, height=height, width=width, encoding=encoding,
                                         is_bigendian=bigendian, step=step, data=np.frombuffer(data, np.uint8))


def test_bgr8_pixels_come_back_as_rgb():
    msg = raw_image("bgr8", 1, 2, 6, bytes([10, 20, 30, 40, 50, 60]))
    assert image_to_rgb(msg).tolist() == [[[30, 20, 10], [60, 50, 40]]]


def test_row_padding_of_step_is_skipped():
    msg = raw_image("mono8", 2, 2, 4, bytes([1, 2, 99, 99, 3, 4, 99, 99]))
    assert image_to_rgb(msg)[:, :, 0].tolist() == [[1, 2], [3, 4]]
    assert image_to_rgb(msg).shape == (2, 2, 3)


def test_16uc1_millimetres_become_metres_and_zero_becomes_nan():
    msg = raw_image("16UC1", 1, 2, 4, np.array([1500, 0], "<u2").tobytes())
    depth = image_to_depth(msg)
    assert depth.dtype == np.float32 and depth[0, 0] == pytest.approx(1.5) and np.isnan(depth[0, 1])


def test_big_endian_depth_is_read_in_its_byte_order():
    msg = raw_image("16UC1", 1, 1, 2, np.array([2000], ">u2").tobytes(), bigendian=1)
    assert image_to_depth(msg)[0, 0] == pytest.approx(2.0)


def test_32fc1_inf_and_negative_depth_are_invalid():
    msg = raw_image("32FC1", 1, 3, 12, np.array([2.5, np.inf, -1.0], "<f4").tobytes())
    depth = image_to_depth(msg)
    assert depth[0, 0] == pytest.approx(2.5) and np.isnan(depth[0, 1:]).all()


def test_an_unsupported_encoding_is_named():
    with pytest.raises(MessageError, match="'yuv422'"):
        image_to_rgb(raw_image("yuv422", 1, 1, 2, bytes(2)))
    with pytest.raises(MessageError, match="step 2 is smaller"):
        image_to_rgb(raw_image("rgb8", 1, 1, 2, bytes(3)))


def test_images_survive_cdr_and_ros1_serialisation(rng):
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 9.0, (4, 5)).astype(np.float32)
    for store, types in ((ROS2, ros2), (ROS1, ros1)):
        serialise = store.serialize_cdr if store is ROS2 else store.serialize_ros1
        deserialise = store.deserialize_cdr if store is ROS2 else store.deserialize_ros1
        name = "sensor_msgs/msg/Image"
        colour = deserialise(serialise(rgb_to_image(types, rgb, 12.25, "cam"), name), name)
        assert np.array_equal(image_to_rgb(colour), rgb) and stamp_seconds(colour.header.stamp) == 12.25
        metres = deserialise(serialise(depth_to_image(types, depth, 1.0, "cam", "32FC1"), name), name)
        assert np.array_equal(image_to_depth(metres), depth)
        millimetres = deserialise(serialise(depth_to_image(types, depth, 1.0, "cam", "16UC1"), name), name)
        assert np.abs(image_to_depth(millimetres) - depth).max() <= 0.0005


def test_compressed_depth_after_its_twelve_byte_header():
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.array([[1234, 0]], np.uint16)).save(buffer, format="PNG")
    header = ros2("std_msgs/msg/Header")(stamp=ros2("builtin_interfaces/msg/Time")(sec=0, nanosec=0), frame_id="")
    msg = ros2("sensor_msgs/msg/CompressedImage")(header=header, format="16UC1; compressedDepth png",
                                                  data=np.frombuffer(bytes(12) + buffer.getvalue(), np.uint8))
    depth = compressed_to_depth(msg)
    assert depth[0, 0] == pytest.approx(1.234) and np.isnan(depth[0, 1])


def test_camera_info_in_both_layouts_and_with_binning():
    camera = PinholeCamera(320, 240, 160.0, 150.0, 159.5, 119.5)
    assert camera_info_to_camera(camera_info_message(ros2, camera, 0.0, "cam")) == camera
    assert camera_info_to_camera(camera_info_message(ros1, camera, 0.0, "cam")) == camera
    binned = camera_info_message(ros2, PinholeCamera(640, 480, 320.0, 300.0, 319.0, 239.0), 0.0, "cam")
    binned.binning_x = binned.binning_y = 2
    assert camera_info_to_camera(binned) == PinholeCamera(320, 240, 160.0, 150.0, 159.5, 119.5)


def test_camera_info_without_focal_length_is_refused():
    info = camera_info_message(ros2, PinholeCamera(4, 3, 1.0, 1.0, 1.5, 1.0), 0.0, "cam")
    info.k = np.zeros(9)
    with pytest.raises(MessageError, match="intrinsic matrix"):
        camera_info_to_camera(info)


def test_yaw_of_a_quaternion_about_z_and_of_an_unnormalised_one():
    quaternion = ros2("geometry_msgs/msg/Quaternion")
    assert yaw_of_quaternion(quaternion(x=0.0, y=0.0, z=math.sin(0.35), w=math.cos(0.35))) == pytest.approx(0.7)
    assert yaw_of_quaternion(quaternion(x=0.0, y=0.0, z=2.0, w=2.0)) == pytest.approx(math.pi / 2)
    with pytest.raises(MessageError, match="no direction"):
        yaw_of_quaternion(quaternion(x=0.0, y=0.0, z=0.0, w=0.0))


def test_odometry_round_trip_through_cdr():
    name = "nav_msgs/msg/Odometry"
    msg = ROS2.deserialize_cdr(ROS2.serialize_cdr(odometry_message(ros2, Pose2D(1.0, -2.0, 2.5), 7.5), name), name)
    stamp, pose = odometry_to_pose(msg)
    assert stamp == 7.5 and (pose.x, pose.y) == (1.0, -2.0) and pose.yaw == pytest.approx(2.5)


def test_command_becomes_a_twist_and_back():
    name = "geometry_msgs/msg/Twist"
    twist = ROS2.deserialize_cdr(ROS2.serialize_cdr(command_to_twist(ros2, Command(0.3, -0.8)), name), name)
    assert (twist.linear.x, twist.angular.z, twist.linear.y, twist.angular.x) == (0.3, -0.8, 0.0, 0.0)
    assert twist_to_command(twist) == Command(0.3, -0.8)
