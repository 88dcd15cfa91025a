"""Jazzy rosbag2 MCAP bags without ROS: writing, opening with checks, and the report of a recorded run."""
