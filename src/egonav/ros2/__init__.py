"""egonav on a ROS 2 robot: the ``egonav-ros2`` node and the pure-Python bridge behind it.

:mod:`egonav.ros2.bridge` turns ROS messages into :class:`~egonav.observation.Observation`\\ s, runs the agent
and turns its commands, status and debug image back into values for messages; it needs no ROS install and
is tested with rosbags' message types. :mod:`egonav.ros2.node` wires it to ``rclpy`` (which comes with a ROS 2
install, not from PyPI) and is imported only when the node starts.
"""
