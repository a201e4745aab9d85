"""Peer process of the ROS smoke test: `pub` publishes sensor_msgs/Imu, `sub` prints the first."""
import sys
import time

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import Imu

from clover_msgs_py.contract import qos


def main(role: str, timeout: float) -> int:
    rclpy.init()
    node = Node(f'smoke_{role}', namespace='clover')
    deadline = time.monotonic() + timeout
    try:
        if role == 'pub':
            pub = node.create_publisher(Imu, 'imu/data_raw', qos.SENSOR_PUB)
            n = 0
            while time.monotonic() < deadline:
                msg = Imu()
                msg.header.frame_id = 'imu_link'
                msg.linear_acceleration.z = 9.81
                msg.header.stamp.sec = n
                pub.publish(msg)
                n += 1
                rclpy.spin_once(node, timeout_sec=0.02)
            return 0
        got = []
        node.create_subscription(Imu, 'imu/data_raw', got.append, qos.SENSOR_SUB)
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not got:
            print('no message', flush=True)
            return 1
        m = got[0]
        print(f'got frame_id={m.header.frame_id} az={m.linear_acceleration.z}', flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv[1], float(sys.argv[2])))
