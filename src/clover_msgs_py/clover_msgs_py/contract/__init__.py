"""The ROS interface contract of the CLOVER stack (docs/interfaces.md).

`names` (topics, services, frames) and `report` (the per-jump report's typed fields) are pure
Python; `qos` needs rclpy and `convert` needs the standard message packages, so import those
submodules explicitly.
"""
