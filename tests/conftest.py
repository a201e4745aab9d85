"""Suite-wide test settings: DDS stays on loopback even when pytest is run by hand; test tiers.

Every test gets one tier marker from its file (README, docs/architecture.md):
- `fast`: in-process and quick (codec, model, detector, link session vs firmware object, layer
  rules): `./scripts/test -m fast`, well under a minute;
- `process`: the integration tier, real processes (virtual robot on a pty, nodes, the `clover`
  CLI, firmware in simavr, ROS graphs);
- `slow`: in-process but long (property-based damage campaigns, optimisation, audio, robustness
  sweeps); also any file not listed here, so that a new file never slips into the quick tier.
"""
import os
from pathlib import Path

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

TESTS = Path(__file__).resolve().parent

FAST = frozenset((
    'test_architecture.py', 'test_pure_cores.py',
    'msgs/test_protocol.py', 'msgs/test_contract.py', 'msgs/test_readiness.py', 'msgs/test_bag.py',
    'msgs/test_settings.py',
    'model/test_model.py', 'model/test_params.py',
    'sim/test_firmware.py', 'sim/test_faults.py',
    'driver/test_session.py', 'driver/test_clock.py', 'driver/test_version.py', 'driver/test_health.py',
    'driver/test_ping.py', 'driver/test_link_outbox.py',
    'analysis/test_segments.py', 'bringup/test_launch_file.py',
))
PROCESS_DIRS = ('bringup/', 'faults/', 'conformance/', 'firmware/')
PROCESS = frozenset((
    'test_ros_smoke.py', 'sim/test_pty.py', 'sim/test_node.py', 'driver/test_driver_node.py',
    'driver/test_ros_surface.py',
    'analysis/test_node.py', 'analysis/test_cli.py', 'model/test_cli.py', 'msgs/test_parameters.py',
))


def tier(path) -> str:
    """'fast', 'process' or 'slow' for a test file."""
    rel = Path(path).resolve().relative_to(TESTS).as_posix()
    if rel in FAST:
        return 'fast'
    if rel in PROCESS or rel.startswith(PROCESS_DIRS):
        return 'process'
    return 'slow'


def pytest_configure(config):
    config.addinivalue_line('markers', 'stress: long runs under CPU hogs (skip with -m "not stress")')
    config.addinivalue_line('markers', 'fast: in-process and quick (./scripts/test -m fast)')
    config.addinivalue_line('markers', 'process: real processes: virtual robot, nodes, CLI, simavr')
    config.addinivalue_line('markers', 'slow: in-process but long')


def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(getattr(pytest.mark, tier(item.path)))
