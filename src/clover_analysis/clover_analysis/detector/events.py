"""Sub-sample event timing on the sensor's low-passed signal, with filter-delay compensation.

An edge is timed where the signal crosses a level between two samples (linear interpolation;
a saturated sample only bounds the signal, so it is used at the clip value and never as a peak)
and moved earlier by the sensor low-pass delay: the time its step response takes to reach the
crossed fraction of the step (2nd-order Butterworth, 62.5 Hz: 50 % after ~3.7 ms).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


def step_response(tau, cutoff_hz: float) -> np.ndarray:
    """Unit step response of a 2nd-order Butterworth low-pass at tau seconds after the step."""
    tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
    w = 2 * math.pi * cutoff_hz
    zw = w / math.sqrt(2.0)                     # zeta * omega_n; omega_d equals it for zeta = 1/sqrt2
    return 1.0 - np.exp(-zw * tau) * (np.cos(zw * tau) + np.sin(zw * tau))


@lru_cache(maxsize=64)
def step_delay(fraction: float, cutoff_hz: float) -> float:
    """Time (s) the filtered step takes to reach `fraction` (0..1) of its height."""
    fraction = min(max(fraction, 1e-6), 0.999)
    lo, hi = 0.0, 10.0 / cutoff_hz
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if step_response(mid, cutoff_hz) < fraction:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def crossing(t0: float, y0: float, t1: float, y1: float, level: float) -> float:
    """Time the straight line through (t0, y0), (t1, y1) crosses `level` (clamped to [t0, t1])."""
    if y1 == y0:
        return 0.5 * (t0 + t1)
    u = (level - y0) / (y1 - y0)
    return t0 + min(max(u, 0.0), 1.0) * (t1 - t0)


def edge_time(t0: float, y0: float, t1: float, y1: float, level: float, base: float,
              height: float, cutoff_hz: float) -> float:
    """True time of a step from `base` by `height` whose filtered trace crosses `level` in [t0, t1]."""
    raw = crossing(t0, y0, t1, y1, level)
    fraction = (level - base) / height if height else 0.5
    return raw - step_delay(abs(fraction), cutoff_hz)


def inverse_step(fraction: float, cutoff_hz: float) -> float:
    """Alias of step_delay: time after a step at which the filtered trace is at `fraction`."""
    return step_delay(float(fraction), cutoff_hz)


def landing_time(t_pre: float, y_pre: float, t_post: float, y_post: float, post_saturated: bool,
                 base: float, step: float, level: float, cutoff_hz: float) -> float:
    """Landing edge: invert the filtered step (height `step`) at the first sample after the edge.

    The impact is modelled as a step from `base` by `step` (m/s^2); an unsaturated first sample
    at a fraction 0.05..0.9 of the step gives t = t_post - s^-1(fraction). Otherwise (saturated,
    or too close to the top) the level crossing with the 50 % delay is used.
    """
    if not post_saturated and step > 0:
        fraction = (y_post - base) / step
        if 0.05 <= fraction <= 0.9:
            return t_post - step_delay(fraction, cutoff_hz)
    return edge_time(t_pre, y_pre, t_post, y_post, level, base, 2 * (level - base), cutoff_hz)
