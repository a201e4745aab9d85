"""/tf_static: the driver publishes base_link -> imu_link as tf2_ros's StaticTransformBroadcaster
does (one TFMessage, latched: depth 1, reliable, transient local), with the type hash of ROS 2
Jazzy's own tf2_msgs (built by scripts/build-tf2-msgs), so a tf2 listener of a full ROS install
that joins at any time gets it; the values are the URDF's imu_joint (src/clover_bringup/test/test_urdf.py
holds the contract's IMU_MOUNT_* equal to it)."""
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import Imu
from tf2_msgs.msg import TFMessage

from clover_msgs_py.contract import names, qos
from clover_sim.testing import SimProcess

from ..ros_harness import RosClient, ros_domain, start_driver, wait_until

pytestmark = pytest.mark.process

# tf2_msgs/msg/TFMessage's RIHS01 hash as Jazzy's released package has it (its type description;
# also in rosbag2 metadata and rmw_zenoh keys of real tf2 publishers): a different hash would make
# a real ROS install's tf2 see another type
REAL_TFMESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def test_late_joining_listener_gets_base_link_to_imu_link():
    domain = ros_domain()
    with SimProcess('--seed', '3') as sim, start_driver(sim.port, domain) as drv:
        with RosClient(domain, name='imu_watch') as ros:
            imu = ros.collect(Imu, names.IMU_DATA_RAW, qos.SENSOR_SUB)
            # IMU data flows: the driver's constructor, which sends /tf_static, is long done
            wait_until(lambda: len(imu) > 5, 30, 'imu/data_raw: ' + drv.output()[-400:])
        with RosClient(domain, name='tf_listener') as late:
            # a new participant after the publish: only transient-local durability delivers it
            tf = late.collect(TFMessage, names.TF_STATIC, qos.TF_STATIC)
            wait_until(lambda: tf, 10, '/tf_static: ' + drv.output()[-400:])
            # the endpoint can be discovered before its node's name (rmw's ros_discovery_info):
            # '_NODE_NAME_UNKNOWN_' until that arrives
            wait_until(lambda: [p.node_name for p in late.node.get_publishers_info_by_topic(names.TF_STATIC)]
                       == [names.DRIVER_NODE], 10, "/tf_static's publisher by node name")
            pubs = late.node.get_publishers_info_by_topic(names.TF_STATIC)
        assert len(tf) == 1, tf                 # sent once, kept once (depth 1)
        (t,) = tf[0].transforms
        assert (t.header.frame_id, t.child_frame_id) == (names.BASE_FRAME, names.IMU_FRAME)
        tr, rot = t.transform.translation, t.transform.rotation
        assert (tr.x, tr.y, tr.z) == names.IMU_MOUNT_XYZ
        assert (rot.x, rot.y, rot.z, rot.w) == names.IMU_MOUNT_QUAT_XYZW
        assert t.header.stamp.sec > 0           # stamped with the driver's clock at its start
        (pub,) = pubs
        assert pub.node_name == names.DRIVER_NODE
        assert pub.topic_type == 'tf2_msgs/msg/TFMessage'
        assert str(pub.topic_type_hash) == REAL_TFMESSAGE_HASH
        assert pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
