"""The executor for the recorder and the analysis node (the stack's busiest subscribers).

rclpy's SingleThreadedExecutor rebuilds its wait set in Python for every message: at 150 Hz
IMU (300+ messages/s for the recorder) that was most of those nodes' CPU (bench/resources.py).
rclpy's EventsExecutor (C++, `rclpy.experimental`) takes each message from the middleware's
new-message callback instead, with no wait set. It picks up entities created while it spins
(a topic the recorder discovers later: tests/bringup/test_record_replay.py,
test_topics_appearing_while_recording_lose_nothing), and it has no guard conditions, which
the recorder does not use. Where it is missing (an older rclpy) the SingleThreadedExecutor is used.
The analysis node went back to the SingleThreadedExecutor once (no live jump report in three of
three runs): that was its best-effort imu/data_raw subscription losing samples under load, on
either executor; it subscribes reliably now (qos.SENSOR_SUB_LOSSLESS) and spins here too.
"""
from __future__ import annotations


def light_executor(context=None):
    """An EventsExecutor on `context` (default context if None), else a SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:      # rclpy before 7.1.x: no EventsExecutor
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def spin_light(executor, context, stop=None, period: float = 0.1) -> None:
    """Spin `executor` until `context` shuts down (or the Event `stop` is set).

    In slices of `period` s: the EventsExecutor's spin() without a timeout busy-waits on the
    clock in rclpy 7.1.6 (a whole core, measured), spin_once with a timeout does not."""
    while context.ok() and (stop is None or not stop.is_set()):
        executor.spin_once(timeout_sec=period)
