"""IMU samples out of an MCAP recording: find the Imu topic, turn messages into arrays."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clover_msgs_py.bag import BagError, list_topics, read_messages
from clover_msgs_py.contract import names

from .errors import AnalysisInputError, NoImuTopicError

IMU_TYPE = 'sensor_msgs/msg/Imu'


@dataclass(frozen=True, eq=False)
class ImuRecording:
    """Samples of one Imu topic: header stamps (ns), accel (N,3) m/s^2, covariance-free."""
    topic: str
    stamps_ns: np.ndarray
    accel: np.ndarray


def pick_imu_topic(path, topic: str | None = None, on_damage=None) -> str:
    """The topic to analyze: `topic` if given, else the Imu topic, preferring */imu/data_raw.

    A damaged file: see clover_msgs_py.bag (`on_damage(health)`, else BagPartialError)."""
    topics = list_topics(path, on_damage)
    imu = [t.name for t in topics if t.type_name == IMU_TYPE]
    if topic is not None:
        if topic not in imu:
            raise NoImuTopicError(f'{path}: no sensor_msgs/Imu topic {topic!r} '
                                  f'(Imu topics: {", ".join(imu) or "none"})')
        return topic
    if not imu:
        raise NoImuTopicError(f'{path}: no sensor_msgs/Imu topic in the recording')
    raw = [t for t in imu if t.endswith('/' + names.IMU_DATA_RAW) or t == names.IMU_DATA_RAW]
    return (raw or imu)[0]


def load_imu(path, topic: str | None = None, on_damage=None) -> ImuRecording:
    """Read every readable Imu message of the chosen topic (BagError/NoImuTopicError: one-line
    errors); a damaged file calls `on_damage(health)` (else raises BagPartialError)."""
    name = pick_imu_topic(path, topic, on_damage)
    stamps, accel = [], []
    for _, _, _, _, msg in read_messages(path, [name], on_damage):
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        a = msg.linear_acceleration
        accel.append((a.x, a.y, a.z))
    if not stamps:
        raise AnalysisInputError(f'{path}: topic {name} has no messages')
    return ImuRecording(topic=name, stamps_ns=np.asarray(stamps, dtype=np.int64),
                        accel=np.asarray(accel, dtype=float))


__all__ = ['BagError', 'ImuRecording', 'load_imu', 'pick_imu_topic']
