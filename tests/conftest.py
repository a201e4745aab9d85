"""Suite-wide test settings: DDS stays on loopback even when pytest is run by hand."""
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


def pytest_configure(config):
    config.addinivalue_line('markers', 'stress: long runs under CPU hogs (skip with -m "not stress")')
