"""Detector thresholds and the sensor facts it compensates for (SI units unless noted)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import AnalysisInputError

G = 9.80665   # m/s^2, the unit of the *_g thresholds


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds of the jump detector, each a physical bound (docs/analysis.md, 'Method')."""
    push_g: float = 2.5               # the decompression push: above this (or clipped) ...
    min_push: float = 0.015           # s ... for at least this long
    max_push_time: float = 0.4        # s, release is at most this before take-off
    release_level_g: float = 0.2      # release: rise above the rest level by this (g)
    rest_window: float = 0.3          # s of rest before the release (rest level, up axis)
    rest_tolerance_g: float = 0.3     # at rest |a| stays within 1 g +- this (reel vibration)
    freefall_g: float = 0.35          # |a| below this on all axes is free fall ...
    quiet_window: float = 0.05        # s ... held this long (one period of a 20 Hz mode)
    air_dv: float = 1.0               # m/s, largest velocity change of the plate in flight (stopper
                                      # -0.35 m/s, ringing <= 0.25 m/s amplitude; contact: g per s)
    min_flight: float = 0.12          # s, shortest flight accepted as a jump
    max_flight: float = 2.0           # s, longest flight accepted (0.6 s is typical)
    takeoff_level_g: float = 1.0      # fallback take-off edge: the plunge through this level
    landing_level_g: float = 1.0      # the landing contact rises through this level (g)
    accel_range_g: float = 4.0        # accelerometer range: |a| >= 0.995 x range is saturated
    noise_g: float = 0.015            # upper bound of the sensor's white noise sd (g), motor EMI incl.
    lowpass_hz: float = 62.5          # the sensor's 2nd-order Butterworth low-pass (compensated)
    gap_factor: float = 1.8           # an interval > gap_factor x nominal is missing samples
    settle: float = 0.25              # s after landing needed before a report is final

    def __post_init__(self) -> None:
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
