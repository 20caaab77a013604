"""The ``egonav-ros2`` node: :class:`~egonav.ros2.bridge.NavigationBridge` on ``rclpy``.

Subscribes (remap as needed): ``colour`` (``sensor_msgs/Image``, or ``CompressedImage`` with parameter
``compressed``), ``depth`` (registered to colour; ``compressedDepth`` with ``compressed``), ``camera_info``,
``odom`` (``nav_msgs/Odometry``, with ``use_odometry``), ``~/goal_node`` (``std_msgs/Int32``) and
``~/goal_image`` (``std_msgs/String``: an image file path). Publishes ``cmd_vel`` (``geometry_msgs/Twist``, or
``TwistStamped`` with ``stamped_cmd_vel``), ``~/status`` (``std_msgs/String``, one JSON object per frame:
phase, matched node, subgoal, goal, stop / hold reasons, command, stage times) and ``~/debug_image``
(``sensor_msgs/Image`` rgb8). A timer stops the robot when no synchronised frame arrived within
``sensor_timeout_s``. Parameters: the fields of :class:`~egonav.ros2.bridge.BridgeConfig` plus
``compressed`` and ``stamped_cmd_vel``; ``config_file`` names an egonav YAML configuration.

``rclpy`` and the ROS message packages come with a ROS 2 install (not from PyPI); this module imports them
only when the node starts.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import sys

import numpy as np

__all__ = ["main"]

NODE_ONLY_PARAMETERS = {"compressed": False, "stamped_cmd_vel": False}


def _ros_types(name: str) -> type:
    """'geometry_msgs/msg/Twist' → the rclpy message class."""
    package, _, message = name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), message)


def _with_bytes(msg):
    """rclpy's uint8[] fields take bytes; the builders fill them with NumPy arrays."""
    if isinstance(getattr(msg, "data", None), np.ndarray):
        msg.data = msg.data.tobytes()
    return msg


def main(argv: list[str] | None = None) -> None:
    """Run the node (``egonav-ros2 --ros-args -p map_dir:=MAPDIR ...``)."""
    try:
        import rclpy
        from rclpy.node import Node
        from rclpy.qos import qos_profile_sensor_data
    except ImportError:
        sys.exit("error: the egonav ROS 2 node needs rclpy, which comes with a ROS 2 install (source "
                 "/opt/ros/<distro>/setup.bash first); rclpy is not on PyPI")
    from egonav.observation import Command
    from egonav.ros2.bridge import BridgeConfig, NavigationBridge, bridge_config_from_parameters
    from egonav.rosmsg import command_to_twist, header_message, rgb_to_image

    class EgoNavNode(Node):
        def __init__(self) -> None:
            super().__init__("egonav")
            defaults = {f.name: (f.default if f.default is not dataclasses.MISSING else "")
                        for f in dataclasses.fields(BridgeConfig)}
            for name, default in {**defaults, **NODE_ONLY_PARAMETERS}.items():
                self.declare_parameter(name, default)
            values = {name: self.get_parameter(name).value for name in defaults}
            self.compressed = bool(self.get_parameter("compressed").value)
            self.stamped = bool(self.get_parameter("stamped_cmd_vel").value)
            self.bridge = NavigationBridge(bridge_config_from_parameters(values))
            image_type = _ros_types("sensor_msgs/msg/CompressedImage" if self.compressed else "sensor_msgs/msg/Image")
            qos = qos_profile_sensor_data
            self.create_subscription(image_type, "colour", lambda m: self._publish(self.bridge.on_colour(m, self._now())), qos)
            self.create_subscription(image_type, "depth", lambda m: self._publish(self.bridge.on_depth(m, self._now())), qos)
            self.create_subscription(_ros_types("sensor_msgs/msg/CameraInfo"), "camera_info", self.bridge.on_camera_info, qos)
            if self.bridge.config.use_odometry:
                self.create_subscription(_ros_types("nav_msgs/msg/Odometry"), "odom",
                                         lambda m: self._publish(self.bridge.on_odometry(m, self._now())), qos)
            self.create_subscription(_ros_types("std_msgs/msg/Int32"), "~/goal_node",
                                     lambda m: self._status(self.bridge.set_goal_node(m.data)), 1)
            self.create_subscription(_ros_types("std_msgs/msg/String"), "~/goal_image",
                                     lambda m: self._status(self.bridge.set_goal_image(m.data)), 1)
            twist = "geometry_msgs/msg/TwistStamped" if self.stamped else "geometry_msgs/msg/Twist"
            self.cmd_vel = self.create_publisher(_ros_types(twist), "cmd_vel", 1)
            self.status_pub = self.create_publisher(_ros_types("std_msgs/msg/String"), "~/status", 10)
            self.debug_pub = self.create_publisher(_ros_types("sensor_msgs/msg/Image"), "~/debug_image", 1)
            self.create_timer(self.bridge.config.sensor_timeout_s / 2, self._watchdog)

        def _now(self) -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        def _watchdog(self) -> None:
            output = self.bridge.watchdog(self._now())
            if output is not None:
                self._publish([output])

        def _status(self, status: dict) -> None:
            self.status_pub.publish(_ros_types("std_msgs/msg/String")(data=json.dumps(status)))

        def _publish(self, outputs) -> None:
            for output in outputs:
                twist = command_to_twist(_ros_types, output.command)
                if self.stamped:
                    twist = _ros_types("geometry_msgs/msg/TwistStamped")(
                        header=header_message(_ros_types, self._now(), "base_link"), twist=twist)
                self.cmd_vel.publish(twist)
                self._status(output.status)
                if output.debug_rgb is not None:
                    self.debug_pub.publish(_with_bytes(rgb_to_image(_ros_types, output.debug_rgb, self._now(), "camera")))

    rclpy.init(args=argv)
    node = EgoNavNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.cmd_vel.publish(command_to_twist(_ros_types, Command.stop()))
        node.destroy_node()
        rclpy.shutdown()
