"""clover_analysis's own tests, also when `colcon test` runs them without the repository's conftest.py:
DDS stays on loopback. (The tiers, fast/process/slow, come from the repository's conftest.py.)"""
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
