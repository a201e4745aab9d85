"""The QoS a command-line subscriber should ask for, chosen from the publishers (as ros2 topic echo).

A best-effort volatile subscription matches every publisher but misses what a transient-local
(latched) publisher kept, e.g. the last jump/report. Asking reliable + transient-local of a
best-effort publisher would match nothing. So: reliable only when every publisher offers it,
transient-local only when every publisher offers it; otherwise the weaker policy, which matches
all of them.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def adapted_qos(node, topic: str, depth: int = 100) -> QoSProfile:
    """QoS for subscribing `topic` (absolute name) from `node`, adapted to its current publishers."""
    infos = node.get_publishers_info_by_topic(topic)
    reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                  for i in infos)
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
