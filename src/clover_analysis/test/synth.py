"""Test-side helpers: the virtual robot's sessions as analyzer samples, and MCAP files of them."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from clover_sim.imu_synth import ImuConfig, McuClock
from clover_sim.synth_session import synthesize_session

G = 9.80665


@lru_cache(maxsize=64)
def session(jumps=1, seed=0, rate=150.0, rest_before=0.5, offset_s=0.0, drift_ppm=0.0):
    """A cached synthesized session (noise, clipping, filter latency, clock offset/drift)."""
    return synthesize_session(jumps, seed=seed, imu=ImuConfig(imu_rate=rate),
                              clock=McuClock(offset_s=offset_s, drift_ppm=drift_ppm),
                              rest_before=rest_before)


def arrays(s, jitter_s=0.0, drop=0.0, seed=0, base_ns=1_700_000_000_000_000_000):
    """(stamps_ns, accel m/s^2, sat) of a session; optional stamp jitter and dropped samples."""
    rng = np.random.default_rng(seed)
    st = np.array([x.t_us for x in s.samples], np.int64) * 1000 + base_ns
    a = np.array([[x.ax, x.ay, x.az] for x in s.samples], float) / 100.0
    sat = np.array([x.sat & 7 for x in s.samples]) != 0
    if jitter_s:
        st = st + (rng.uniform(-jitter_s, jitter_s, len(st)) * 1e9).astype(np.int64)
    if drop:
        keep = rng.random(len(st)) >= drop
        st, a, sat = st[keep], a[keep], sat[keep]
    return st, a, sat


def truth_times(tr, base_ns=1_700_000_000_000_000_000):
    """(t_takeoff, t_landing) of a JumpTruth in the samples' stamp base (s)."""
    return ((tr.mcu_takeoff_us * 1000 + base_ns) * 1e-9, (tr.mcu_landing_us * 1000 + base_ns) * 1e-9)


def write_mcap(path, stamps, accel, topic='/clover/imu/data_raw', extra=True):
    """An MCAP recording of the samples as sensor_msgs/Imu (plus an unrelated Float64 topic)."""
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    from clover_msgs_py.bag import BagWriter
    from clover_msgs_py.contract.convert import time_from_ns
    with BagWriter(path) as w:
        if topic:
            w.add_topic(topic, 'sensor_msgs/msg/Imu')
        if extra:
            w.add_topic('/clover/jump/efficiency', 'std_msgs/msg/Float64')
            w.write('/clover/jump/efficiency', Float64(data=0.5), int(stamps[0]), int(stamps[0]))
        if topic:
            for s, (x, y, z) in zip(stamps.tolist(), accel.tolist()):
                m = Imu()
                m.header.stamp = time_from_ns(s)
                m.header.frame_id = 'imu_link'
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = x, y, z
                w.write(topic, m, s, s)
