"""Detector thresholds and the sensor facts it compensates for (SI units unless noted)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import AnalysisInputError

G = 9.80665   # m/s^2, the unit of the *_g thresholds


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds of the jump detector; defaults fit the BNO055 at 150 Hz / +-4 g (docs/analysis.md)."""
    freefall_g: float = 0.35          # |a| below this is free fall (ringing decays under it)
    min_flight: float = 0.12          # s, shortest flight accepted as a jump
    max_flight: float = 2.0           # s, longest flight accepted (0.6 s is typical)
    push_g: float = 2.5               # specific force of the push phase just before take-off
    min_push: float = 0.015           # s, the push must stay above push_g this long
    push_window: float = 0.060        # s, take-off is within this before the free fall run
    takeoff_level_g: float = 1.0      # take-off is where the plunge crosses this level
    landing_level_g: float = 1.0      # landing is where the impact edge crosses this level
    landing_step_g: float = 4.0       # typical height of the landing impact step (g)
    release_level_g: float = 0.2      # release: rise above rest by this (g)
    max_push_time: float = 0.4        # s, release is at most this before take-off
    rest_window: float = 0.3          # s before release used for the rest level and up axis
    accel_range_g: float = 4.0        # accelerometer range: |a| >= 0.995 x range is saturated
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
