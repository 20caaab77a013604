"""Launch the egonav node with the package's parameters file; remap the topics to your robot's.

    ros2 launch $(python -c "import egonav.ros2, pathlib; print(pathlib.Path(egonav.ros2.__file__).parent)")/launch/egonav.launch.py \
        params_file:=my_params.yaml
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PARAMS = Path(__file__).resolve().parents[1] / "params.yaml"


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=str(PARAMS), description="egonav node parameters"),
        Node(
            executable="egonav-ros2",
            name="egonav",
            output="screen",
            parameters=[LaunchConfiguration("params_file")],
            remappings=[
                ("colour", "/camera/color/image_raw"),
                ("depth", "/camera/aligned_depth_to_color/image_raw"),
                ("camera_info", "/camera/color/camera_info"),
                ("odom", "/odom"),
                ("cmd_vel", "/cmd_vel"),
            ],
        ),
    ])
