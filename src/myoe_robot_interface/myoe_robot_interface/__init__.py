"""The robot side of MYOE-ROS, in plain numpy and rclpy (no torch): the robot contract, the
message conversions, the node helpers, the hardware base and the pty-emulator base."""
