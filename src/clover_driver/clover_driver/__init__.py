"""Bluetooth-serial link to the CLOVER robot and its ROS driver node."""
