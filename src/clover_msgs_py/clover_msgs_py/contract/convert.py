"""Conversions between wire messages / reports and standard ROS messages (REP 145, REP 103).

Needs the standard message packages (sensor_msgs, diagnostic_msgs, builtin_interfaces), not
rclpy itself. Covariances are diagonal from configured standard deviations (the BNO055
reports none); a field that is not reported gets covariance[0] = -1 per sensor_msgs/Imu.
"""
from __future__ import annotations

import math

from dataclasses import dataclass

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import Imu, MagneticField, Temperature, TimeReference
from tf2_msgs.msg import TFMessage   # built from ROS 2 Jazzy's sources by scripts/build-tf2-msgs

from ..protocol import Event, EventKind, ImuAux, ImuSample
from ..protocol.scaling import ACCEL_LSB_PER_MPS2, GYRO_LSB_PER_RADPS, QUAT_LSB_PER_UNIT
from . import names
from .report import JumpReport, SessionStats


@dataclass(frozen=True)
class ImuNoise:
    """Configured noise standard deviations (the driver's REP 145 *_stddev parameters), SI units."""
    linear_acceleration_stddev: float = 0.08   # m/s^2 (BNO055 noise density x bandwidth)
    angular_velocity_stddev: float = 0.003     # rad/s
    orientation_stddev: float = 0.02           # rad
    magnetic_field_stddev: float = 1e-6        # T


def time_from_ns(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return t.sec * 1_000_000_000 + t.nanosec


def _diag(stddev: float) -> list[float]:
    v = stddev * stddev
    return [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]


_NOT_REPORTED = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


class ImuConverter:
    """Builds imu/data_raw and imu/data messages for one frame id and noise, on the 150 Hz path.

    Covariances and frame id are set once; each call fills two message objects it owns and
    returns them, so publish them (publishing copies) before the next call.
    """

    def __init__(self, frame_id: str, noise: ImuNoise) -> None:
        self.raw = Imu()
        self.raw.header.frame_id = frame_id
        self.raw.angular_velocity_covariance = _diag(noise.angular_velocity_stddev)
        self.raw.linear_acceleration_covariance = _diag(noise.linear_acceleration_stddev)
        self.raw.orientation_covariance = list(_NOT_REPORTED)
        self.data = Imu()
        self.data.header.frame_id = frame_id
        self.data.angular_velocity_covariance = self.raw.angular_velocity_covariance
        self.data.linear_acceleration_covariance = self.raw.linear_acceleration_covariance
        self._orientation_cov = _diag(noise.orientation_stddev)
        self._has_orientation: bool | None = None

    def __call__(self, sample: ImuSample, stamp_ns: int) -> tuple[Imu, Imu]:
        raw, data = self.raw, self.data
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        for msg in (raw, data):
            stamp = msg.header.stamp
            stamp.sec, stamp.nanosec = sec, nanosec
            av, la = msg.angular_velocity, msg.linear_acceleration
            av.x, av.y, av.z = sample.gx / GYRO_LSB_PER_RADPS, sample.gy / GYRO_LSB_PER_RADPS, sample.gz / GYRO_LSB_PER_RADPS
            la.x, la.y, la.z = sample.ax / ACCEL_LSB_PER_MPS2, sample.ay / ACCEL_LSB_PER_MPS2, sample.az / ACCEL_LSB_PER_MPS2
        reported = bool(sample.qw or sample.qx or sample.qy or sample.qz)
        if reported:
            o = data.orientation
            o.w, o.x, o.y, o.z = (sample.qw / QUAT_LSB_PER_UNIT, sample.qx / QUAT_LSB_PER_UNIT,
                                  sample.qy / QUAT_LSB_PER_UNIT, sample.qz / QUAT_LSB_PER_UNIT)
        if reported is not self._has_orientation:
            data.orientation_covariance = self._orientation_cov if reported else list(_NOT_REPORTED)
            if not reported:
                data.orientation.w = data.orientation.x = data.orientation.y = data.orientation.z = 0.0
            self._has_orientation = reported
        return raw, data


def imu_messages(sample: ImuSample, stamp_ns: int, frame_id: str, noise: ImuNoise) -> tuple[Imu, Imu]:
    """(imu/data_raw, imu/data) for one sample, as new messages (ImuConverter for streams)."""
    return ImuConverter(frame_id, noise)(sample, stamp_ns)


def mag_message(aux: ImuAux, stamp_ns: int, frame_id: str, noise: ImuNoise) -> MagneticField:
    """imu/mag in tesla."""
    msg = MagneticField()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z = aux.magnetic_field
    msg.magnetic_field_covariance = _diag(noise.magnetic_field_stddev)
    return msg


def temperature_message(aux: ImuAux, stamp_ns: int, frame_id: str) -> Temperature:
    """imu/temperature in degC (the BNO055 reports whole degrees: variance 1/12 degC^2)."""
    msg = Temperature()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.temperature = float(aux.temperature_c)
    msg.variance = 1.0 / 12.0
    return msg


def static_transform_message(parent: str, child: str, stamp_ns: int,
                             xyz: tuple[float, float, float],
                             quat_xyzw: tuple[float, float, float, float]) -> TFMessage:
    """The /tf_static message of one fixed transform `parent -> child` (the pose of `child` in
    `parent`: translation in m, rotation as a unit quaternion x, y, z, w), as tf2_ros's
    StaticTransformBroadcaster sends it: a TFMessage holding one TransformStamped."""
    t = TransformStamped()
    t.header.stamp = time_from_ns(stamp_ns)
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = map(float, xyz)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = map(float, quat_xyzw)
    return TFMessage(transforms=[t])


def event_message(kind_name: str, event_ns: int, time_ref_ns: int, frame_id: str) -> TimeReference:
    """TimeReference for a jump/robot event, as sensor_msgs/TimeReference defines its fields:
    `header.stamp` = the system time at which the event happened (the stamp clock of the IMU
    messages), `time_ref` = the same instant on the external time source's clock, `source` =
    the event kind in lower case."""
    msg = TimeReference()
    msg.header.stamp = time_from_ns(event_ns)
    msg.header.frame_id = frame_id
    msg.time_ref = time_from_ns(time_ref_ns)
    msg.source = names.event_source(kind_name)
    return msg


def robot_event_message(event: Event, event_ns: int, frame_id: str) -> TimeReference:
    """TimeReference for an EVENT frame from the MCU (unknown kinds keep their number): stamped
    at `event_ns` (its MCU time mapped by the driver's clock), `time_ref` = the MCU's own clock
    at the event (its micros() t_us: since the MCU's boot, wrapping every 2^32 us = 71.6 min)."""
    try:
        kind_name = EventKind(event.kind).name
    except ValueError:
        kind_name = f'kind_{event.kind}'
    return event_message(kind_name, event_ns, event.t_us * 1000, frame_id)


def report_status(report: JumpReport | SessionStats, name: str, hardware_id: str = 'clover') -> DiagnosticStatus:
    """A report as DiagnosticStatus: level WARN when it carries quality flags, else OK."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    flags = getattr(report, 'flags', ())
    status.level = DiagnosticStatus.WARN if flags else DiagnosticStatus.OK
    if isinstance(report, JumpReport):
        bounded = math.isfinite(report.flight_time_bound)
        status.message = (f'jump {report.index}: flight {report.flight_time * 1e3:.1f}'
                          + (f' +- {report.flight_time_bound * 1e3:.1f}' if bounded else '') + ' ms, '
                          f'v0 {report.v0:.3f} m/s, efficiency {report.efficiency * 100:.1f} %'
                          + (f' ({report.efficiency_low * 100:.1f}-{report.efficiency_high * 100:.1f})'
                             if bounded else '')
                          + (f' [{",".join(flags)}]' if flags else ''))
    else:
        status.message = f'{report.n_jumps} jumps'
    status.values = [KeyValue(key=k, value=v) for k, v in report.to_key_values()]
    return status


def jump_report_from_status(status: DiagnosticStatus) -> JumpReport:
    """Typed accessor: the JumpReport carried by a jump/report (or sim/truth) status."""
    return JumpReport.from_key_values((kv.key, kv.value) for kv in status.values)


def session_stats_from_status(status: DiagnosticStatus) -> SessionStats:
    """Typed accessor: the SessionStats carried by a jump/session status."""
    return SessionStats.from_key_values((kv.key, kv.value) for kv in status.values)
