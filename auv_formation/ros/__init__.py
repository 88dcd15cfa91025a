"""The controller's ROS 2 layer: the controller node, several of them in one process, and their plumbing
(executor, QoS, stamps). Everything that imports rclpy lives in a ``ros`` subpackage."""
