"""src/clover_bringup/urdf/clover.urdf: the frames the stack's messages name (REP 105), the
transform the driver sends on /tf_static (the contract's IMU_MOUNT_*) and robot_state_publisher
would on a full ROS install (docs/interfaces.md, Frames)."""
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from clover_driver.config import DriverConfig
from clover_msgs_py.contract import names

pytestmark = pytest.mark.fast

URDF = Path(__file__).resolve().parents[1] / 'urdf' / 'clover.urdf'


def test_base_link_to_imu_link_is_one_fixed_identity_joint():
    robot = ET.parse(URDF).getroot()
    assert robot.tag == 'robot' and robot.get('name') == 'clover'
    assert {link.get('name') for link in robot.findall('link')} == {'base_link', names.IMU_FRAME}
    (joint,) = robot.findall('joint')
    assert joint.get('type') == 'fixed'
    assert joint.find('parent').get('link') == names.BASE_FRAME == 'base_link'
    # the frame the driver stamps its messages with, by default
    assert joint.find('child').get('link') == names.IMU_FRAME == DriverConfig().frame_id
    origin = joint.find('origin')
    assert [float(v) for v in origin.get('xyz').split()] == [0.0, 0.0, 0.0]
    assert [float(v) for v in origin.get('rpy').split()] == [0.0, 0.0, 0.0]
    # what the driver publishes on /tf_static is this joint: URDF rpy (fixed axes x, y, z) as a
    # quaternion x, y, z, w
    roll, pitch, yaw = (float(v) for v in origin.get('rpy').split())
    cr, sr, cp, sp, cy, sy = (f(a / 2) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    quat = (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)
    assert [float(v) for v in origin.get('xyz').split()] == pytest.approx(names.IMU_MOUNT_XYZ, abs=1e-12)
    assert quat == pytest.approx(names.IMU_MOUNT_QUAT_XYZW, abs=1e-12)


def test_the_urdf_is_installed_with_the_package():
    installed = Path(sys.prefix) / 'share' / 'clover_bringup' / 'urdf' / 'clover.urdf'
    if not installed.exists() and not (Path(sys.prefix) / 'share' / 'clover_bringup').exists():
        pytest.skip('clover_bringup not installed into this prefix (colcon runs it from its own)')
    assert installed.read_text() == URDF.read_text()
