"""QoS profiles of the contract (REP 2003).

Sensor topics are published reliable (SystemDefault-like, depth 10) so that reliable recorders
and best-effort subscribers can both match; their subscribers use SENSOR_SUB (best effort).
Events and reports are reliable and transient-local, so a late subscriber (an operator CLI
started after a jump) still gets the last few.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR_PUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
SENSOR_SUB = qos_profile_sensor_data
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
