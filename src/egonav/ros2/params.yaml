# Parameters of the egonav ROS 2 node (egonav-ros2); the fields of egonav.ros2.bridge.BridgeConfig.
egonav:
  ros__parameters:
    map_dir: /path/to/map            # an egonav map folder (egonav map build --bag ...)
    preset: egonav+                  # an egonav preset (egonav config presets)
    config_file: ""                  # an egonav YAML configuration on top of the preset ('' none)
    goal_node: -1                    # the goal at start (-1: wait for ~/goal_node or ~/goal_image)
    goal_image: ""                   # or an image file of the goal
    camera_height_m: 0.88            # optical centre above the floor (m)
    camera_pitch_down_deg: 0.0       # camera pitched down (deg)
    camera_forward_m: 0.0            # camera ahead of the base origin (m)
    slop_s: 0.05                     # depth and odometry partner a colour frame within this (s)
    sensor_timeout_s: 0.5            # stop when no synchronised frame arrived for this long (s)
    use_odometry: true               # synchronise nav_msgs/Odometry on 'odom' and give it to the agent
    control_period_s: 0.2            # the camera rate the robot runs at (s per frame)
    compressed: false                # colour as CompressedImage and depth as compressedDepth
    stamped_cmd_vel: false           # publish geometry_msgs/TwistStamped instead of Twist
