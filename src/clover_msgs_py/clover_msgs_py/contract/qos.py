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
# best effort too, but a second of history: for consumers that must not lose a sample when their
# executor stalls for a few tens of ms on a loaded machine (the jump analysis: one lost sample
# at take-off or landing moves the flight time by a whole sample period)
SENSOR_SUB_LOSSLESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# readiness: latched, the last status per node is what counts
READINESS_PUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
READINESS_SUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
