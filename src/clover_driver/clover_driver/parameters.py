"""The driver's ROS parameter descriptors: description, range, read-only, in one table.

`ros2 param describe` / `clover param describe` show them; rclpy enforces the ranges and
read_only on every set (the node's callback then checks what a range cannot say, e.g. the open
end of (0, 1]). Ranges are the limits DriverConfig checks; parameters without a closed range
carry theirs in the description. Only RUNTIME_PARAMETERS can change while the driver runs.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

RUNTIME_PARAMETERS = ('wind_speed', 'wind_max_duration')   # the rest is read at start

# name: (description, (min, max) or None)
TABLE: dict[str, tuple[str, tuple[float, float] | None]] = {
    'port': ('robot serial port or pyserial URL (/dev/rfcomm0, a pty, socket://host:port)', None),
    'baud': ('serial baud rate (> 0; SPP ignores it)', None),
    'imu_rate': ('IMU rate requested with STREAM [Hz]', (1, 1000)),
    'frame_id': ('frame_id of the IMU messages (REP 145)', None),
    'linear_acceleration_stddev': ('accelerometer noise stddev for the covariance [m/s^2], >= 0', None),
    'angular_velocity_stddev': ('gyroscope noise stddev for the covariance [rad/s], >= 0', None),
    'orientation_stddev': ('orientation stddev for the covariance [rad], >= 0', None),
    'magnetic_field_stddev': ('magnetometer noise stddev for the covariance [T], >= 0', None),
    'heartbeat_rate': ('heartbeats to the robot [Hz]; its watchdog trips after 300 ms', (4.0, 100.0)),
    'link_timeout': ('silence that means the link is lost [s], > 0.05', None),
    'handshake_timeout': ('wait for HELLO_REPLY after opening the port [s], > 0', None),
    'command_timeout': ('per command, retransmissions included [s], > 0', None),
    'retransmit_interval': ('between retransmissions of an unacknowledged command [s], '
                            '(0, command_timeout]', None),
    'reconnect_min': ('first reconnect delay [s]; doubles up to reconnect_max', None),
    'reconnect_max': ('longest reconnect delay [s], >= reconnect_min', None),
    'wind_speed': ('reel speed as a fraction of full speed, (0, 1]; changes the next wind', (0.0, 1.0)),
    'wind_max_duration': ('the reel stops by itself after this [s]', (0.001, 65.535)),
    'clock_asymmetry': ('known (down - up) minimum-delay difference of the link [s]', (-1.0, 1.0)),
    'diagnostics_rate': ('/diagnostics publishing rate [Hz], (0, 50]', (0.0, 50.0)),
}


def descriptor(name: str, default) -> ParameterDescriptor:
    """The ParameterDescriptor of one driver parameter (its type follows `default`)."""
    text, bounds = TABLE[name]
    d = ParameterDescriptor(name=name, description=text, read_only=name not in RUNTIME_PARAMETERS)
    if bounds is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            d.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(bounds[0]),
                                                         to_value=float(bounds[1]), step=0.0)]
    return d
