"""Settings of the audio jump timing, with the physical reason for each (docs/audio.md)."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import AnalysisInputError


@dataclass(frozen=True)
class AudioConfig:
    """Thresholds in dB above the local background; windows in seconds."""

    hop: float = 0.00025                 # envelope step (11 samples at 44.1 kHz)
    window: float = 0.0005               # envelope energy window
    background: float = 0.3              # running-median window of the background level
    onset_db: float = 8.0                # an onset: this far above the background (a 1 ms
                                         # envelope of noise exceeds 8 dB with p ~ 1e-9) ...
    foot_db: float = 6.0                 # within stopper_gap before a spike, the foot engage
                                         # needs only this (15 ms of search: p ~ 1e-8 per jump)
    rise_db: float = 6.0                 # ... and this much above the preceding rise_lookback
    rise_lookback: float = 0.002
    spike_db: float = 15.0               # the leg-stopper spike: "high amplitude"
    landing_within_db: float = 10.0      # landing: first onset within this of the flight
                                         # window's loudest (a bounce comes later and softer)
    decompression: tuple = (0.015, 0.5)  # release -> take-off (paper 95 ms, model 34-135 ms)
    stopper_gap: tuple = (0.001, 0.015)   # foot engage -> leg stopper (~5 ms)
    flight: tuple = (0.15, 1.5)          # take-off -> landing (v0 0.7..7.4 m/s)
    require_motor: bool = True           # the reel's whine must end at the release
    motor_before: float = 1.5            # s of winding looked at before the release
    motor_prominence_db: float = 6.0     # a whine line: this far above its spectral neighbours
    motor_drop_db: float = 6.0           # ... and falls after the release: > half of this to
                                         # count at all, full confidence at 1.5 x
    min_confidence: float = 0.3

    @classmethod
    def for_robot(cls, E_P: float, m_T: float, g: float, **kw) -> 'AudioConfig':
        """Flight window capped by physics: no jump beats 100 % efficiency, so
        flight <= 2 sqrt(2 E_P / m_T) / g (+5 %); per dyad E_P, m_T as in the model."""
        top = 1.05 * 2.0 * math.sqrt(2.0 * E_P / m_T) / g
        lo = cls.flight[0] if 'flight' not in kw else kw['flight'][0]
        return cls(**({'flight': (lo, max(top, 1.01 * lo))} | kw))

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if any(isinstance(x, bool) for x in vals) and f.name != 'require_motor':
                raise AnalysisInputError(f'audio setting {f.name} must be a number')
            if f.name != 'require_motor' and not all(math.isfinite(x) and x >= 0 for x in vals):
                raise AnalysisInputError(f'audio setting {f.name} must be finite and >= 0, got {v!r}')
        for name in ('decompression', 'stopper_gap', 'flight'):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise AnalysisInputError(f'audio setting {name} needs lo < hi, got {lo}:{hi}')
