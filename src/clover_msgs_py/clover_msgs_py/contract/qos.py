"""QoS profiles of the contract (REP 2003).

Sensor topics are published reliable (SystemDefault-like, 1 s of the 500 Hz jump capture deep) so that reliable recorders
and best-effort subscribers can both match; lossy consumers use SENSOR_SUB (best effort), the
analysis and the tests that count samples SENSOR_SUB_LOSSLESS (reliable).
Events and reports are reliable and transient-local, so a late subscriber (an operator CLI
started after a jump) still gets the last few.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from ..protocol.scaling import CAPTURE_RATE_HZ

# the fastest stream on imu/data_raw: the jump capture's 500 Hz (the fusion mode gives 100 Hz)
SENSOR_RATE_MAX = int(CAPTURE_RATE_HZ)

# depth: 1 s of the jump capture: a reliable subscriber whose DDS receive thread is starved for
# up to a second on a loaded machine still gets every sample re-sent from the publisher's history
# (150, sized for 150 Hz, was 0.3 s of the capture: 3-4 % of a capture lost beside a busy process)
SENSOR_PUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SENSOR_RATE_MAX,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
SENSOR_SUB = qos_profile_sensor_data
# for consumers that must not lose a sample (the jump analysis: one lost sample at take-off or
# landing moves the flight time by a whole sample period; lost push samples lose the jump):
# reliable, so a sample dropped in transport is re-sent (best effort lost samples under load:
# no live report while the reliable recorder had every sample), and 2 s of the jump capture's
# history to ride out executor stalls. Matches the reliable SENSOR_PUB (and a replay of it); a best-effort
# publisher does not match it (rclpy warns of the incompatible QoS; readiness stays "not matched").
SENSOR_SUB_LOSSLESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2 * SENSOR_RATE_MAX,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# /tf_static: tf2_ros's StaticTransformBroadcaster's and StaticListenerQoS's profile (depth 1,
# reliable, transient local), so a tf2 listener that joins late still gets the transforms
TF_STATIC = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
# the driver's auth session nonce: latched, one value per driver run
SESSION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# readiness: latched, the last status per node is what counts
READINESS_PUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
READINESS_SUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock of `clover replay --clock`: rclcpp::ClockQoS, what rosbag2's player publishes it with and
# rclpy's TimeSource (use_sim_time) subscribes with: the newest value only, best effort
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.VOLATILE)
