"""Driver settings as one validated dataclass; the node's ROS parameters map onto its fields."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .errors import DriverConfigError


@dataclass(frozen=True)
class DriverConfig:
    """Everything the link core and the node need; units SI (s, Hz, m/s^2, rad/s, rad, T)."""
    port: str = '/dev/rfcomm0'           # any pyserial URL: device path, pty, socket://, loop://
    baud: int = 115200
    imu_rate: int = 150                  # Hz requested with STREAM
    frame_id: str = 'imu_link'
    linear_acceleration_stddev: float = 0.08
    angular_velocity_stddev: float = 0.003
    orientation_stddev: float = 0.02
    magnetic_field_stddev: float = 1e-6
    heartbeat_rate: float = 10.0         # Hz; the robot's watchdog trips after 300 ms of silence
    link_timeout: float = 0.5            # s without a valid frame = link lost
    handshake_timeout: float = 1.0       # s to get HELLO_REPLY after opening the port
    command_timeout: float = 1.0         # s per command, retransmissions included
    retransmit_interval: float = 0.15    # s between retransmissions of an unacknowledged command
    reconnect_min: float = 0.5           # s, first reconnect delay; doubles up to reconnect_max
    reconnect_max: float = 5.0
    wind_speed: float = 0.5              # fraction of full reel speed, (0, 1]
    wind_max_duration: float = 20.0      # s, the reel stops by itself after this
    clock_asymmetry: float = 0.0         # s, known (down - up) minimum-delay difference of the link
    diagnostics_rate: float = 1.0        # Hz

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            expected = {'int': int, 'float': (int, float), 'str': str}[f.type]
            if isinstance(value, bool) or not isinstance(value, expected):
                raise DriverConfigError(f'parameter {f.name!r} must be {f.type}, got {value!r}')
            if isinstance(value, float) and not math.isfinite(value):
                raise DriverConfigError(f'parameter {f.name!r} must be finite, got {value!r}')
        checks = [
            (bool(self.port.strip()), 'port must not be empty'),
            (self.baud > 0, 'baud must be positive'),
            (1 <= self.imu_rate <= 1000, 'imu_rate must be 1..1000 Hz'),
            (bool(self.frame_id.strip()), 'frame_id must not be empty'),
            (min(self.linear_acceleration_stddev, self.angular_velocity_stddev,
                 self.orientation_stddev, self.magnetic_field_stddev) >= 0, '*_stddev must be >= 0'),
            (4.0 <= self.heartbeat_rate <= 100.0, 'heartbeat_rate must be 4..100 Hz (watchdog is 300 ms)'),
            (self.link_timeout > 0.05, 'link_timeout must be > 0.05 s'),
            (self.handshake_timeout > 0, 'handshake_timeout must be > 0'),
            (self.command_timeout > 0, 'command_timeout must be > 0'),
            (0 < self.retransmit_interval <= self.command_timeout,
             'retransmit_interval must be in (0, command_timeout]'),
            (0 < self.reconnect_min <= self.reconnect_max, 'need 0 < reconnect_min <= reconnect_max'),
            (0 < self.wind_speed <= 1, 'wind_speed must be in (0, 1]'),
            (0.001 <= self.wind_max_duration <= 65.535, 'wind_max_duration must be 0.001..65.535 s'),
            (abs(self.clock_asymmetry) < 1, 'clock_asymmetry must be below 1 s'),
            (0 < self.diagnostics_rate <= 50, 'diagnostics_rate must be in (0, 50] Hz'),
        ]
        for ok, reason in checks:
            if not ok:
                raise DriverConfigError(reason)

    @classmethod
    def names(cls) -> list[str]:
        """Field (= ROS parameter) names."""
        return [f.name for f in fields(cls)]
