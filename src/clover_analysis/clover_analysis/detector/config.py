"""Detector thresholds and the sensor facts it compensates for (SI units unless noted)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from clover_msgs_py.settings import check, setting

from ..errors import AnalysisInputError

G = 9.80665   # m/s^2, the unit of the *_g thresholds


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds of the jump detector, each a physical bound (docs/analysis.md, 'Method').

    Also the `clover_analysis` node's parameters (start-only), each with its range."""
    push_g: float = setting(2.5, 'the decompression push: above this (or clipped) ... [g]', range=(0.5, 16.0))
    min_push: float = setting(0.015, '... for at least this long [s]', range=(0.001, 0.5))
    max_push_time: float = setting(0.4, 'release is at most this before take-off [s]', range=(0.01, 2.0))
    release_level_g: float = setting(0.2, 'release: rise above the rest level by this [g]', range=(0.01, 4.0))
    rest_window: float = setting(0.3, 'rest before the release (rest level, up axis) [s]', range=(0.01, 5.0))
    rest_tolerance_g: float = setting(0.3, 'at rest |a| stays within 1 g +- this (reel vibration) [g]',
                                      range=(0.01, 2.0))
    freefall_g: float = setting(0.35, '|a| below this on all axes is free fall ... [g]', range=(0.01, 1.0))
    quiet_window: float = setting(0.05, '... held this long (one period of a 20 Hz mode) [s]',
                                  range=(0.005, 1.0))
    # largest velocity change of the plate in flight (stopper -0.35 m/s, ringing <= 0.25 m/s
    # amplitude; contact: g per s)
    air_dv: float = setting(1.0, 'largest velocity change of the plate in flight [m/s]', range=(0.01, 10.0))
    min_flight: float = setting(0.12, 'shortest flight accepted as a jump [s]', range=(0.01, 5.0))
    max_flight: float = setting(2.0, 'longest flight accepted (0.6 s is typical) [s]', range=(0.05, 10.0))
    takeoff_level_g: float = setting(1.0, 'fallback take-off edge: the plunge through this level [g]',
                                     range=(0.05, 4.0))
    landing_level_g: float = setting(1.0, 'the landing contact rises through this level [g]', range=(0.05, 4.0))
    accel_range_g: float = setting(4.0, 'accelerometer full scale: |a| >= 0.995 x range is saturated [g]',
                                   range=(2.0, 16.0), choices=(2.0, 4.0, 8.0, 16.0))
    noise_g: float = setting(0.015, "upper bound of the sensor's white-noise sd, motor EMI incl. [g]",
                             range=(1e-4, 1.0))
    lowpass_hz: float = setting(62.5, "the sensor's 2nd-order Butterworth low-pass (compensated) [Hz]",
                                range=(1.0, 1000.0))
    gap_factor: float = setting(1.8, 'an interval > gap_factor x nominal is missing samples',
                                range=(1.01, 10.0))
    settle: float = setting(0.25, 'after landing, needed before a report is final [s]', range=(0.01, 10.0))

    def __post_init__(self) -> None:
        check(self, AnalysisInputError)
        for f in fields(self):
            value = getattr(self, f.name)
            if not value > 0:
                raise AnalysisInputError(f'detector threshold {f.name} must be > 0, got {value!r}')
        if self.min_flight >= self.max_flight:
            raise AnalysisInputError('min_flight must be < max_flight')

    def replace(self, **changes) -> DetectorConfig:
        """A copy with some thresholds changed (validated)."""
        from dataclasses import replace
        return replace(self, **changes)
