"""The simulator's ROS 2 layer: the simulator node, the bringup, the live monitor, recording and replay,
parameter files and the tools around them. Everything that imports rclpy lives in a ``ros`` subpackage."""
