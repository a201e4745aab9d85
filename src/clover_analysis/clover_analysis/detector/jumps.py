"""Segmenting a trace into jumps: free fall preceded by a push, bounded by a landing impact.

A jump needs all three signatures in order: a push phase (>= push_g for >= min_push, the latch
release to take-off), a free-fall run (|a| < freefall_g, all axes, so tipping over or carrying
never qualifies) of min_flight..max_flight, and a landing edge. A drop from the hand has no push,
a bump no free fall, a tip-over keeps |a| ~ 1 g: none is a jump. A free fall that runs to the end
of the data after a push is reported as an incomplete jump.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clover_msgs_py.contract.report import (FLAG_AMBIGUOUS, FLAG_INCOMPLETE, FLAG_LOW_CONFIDENCE,
                                            FLAG_MISSING_SAMPLES, FLAG_SATURATED)

from .config import G, DetectorConfig
from .events import edge_time, landing_time
from .signal import Trace, up_axis

MERGE_GAP = 0.030     # s: free-fall runs split by a shorter wobble (< 1 g) are one flight


@dataclass(frozen=True)
class JumpEvents:
    """Detected event times of one jump (s, stamp base; NaN when not seen) and quality."""
    t_release: float
    t_takeoff: float
    t_landing: float
    flags: tuple[str, ...]
    confidence: float
    i_takeoff: int            # index of the last push sample before take-off
    i_landing: int            # index of the first sample after the landing edge (-1: none)

    @property
    def complete(self) -> bool:
        """True when the landing was seen."""
        return not math.isnan(self.t_landing)


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[start, end) index pairs of the True runs of a boolean array."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def flight_runs(trace: Trace, config: DetectorConfig) -> list[tuple[int, int]]:
    """Candidate flights: free-fall runs (merged across short sub-1 g wobbles) as [a, b)."""
    ff = (trace.norm < config.freefall_g * G) & ~trace.saturated
    starts, ends = _runs(ff)
    merged: list[list[int]] = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        if merged:
            pa, pb = merged[-1]
            if (trace.t[a] - trace.t[pb - 1] <= MERGE_GAP
                    and trace.norm[pb:a].max(initial=0.0) < G and not trace.saturated[pb:a].any()):
                merged[-1][1] = b
                continue
        merged.append([a, b])
    return [(a, b) for a, b in merged if trace.t[b - 1] - trace.t[a] >= 0.5 * config.min_flight]


def detect(trace: Trace, config: DetectorConfig = DetectorConfig()) -> list[JumpEvents]:
    """All jumps in a trace, in time order (complete and incomplete)."""
    out = []
    last_landing = -math.inf
    scratch = np.empty(len(trace))   # up-force, filled per jump only where that jump reads it
    for a, b in flight_runs(trace, config):
        if trace.t[a] <= last_landing:
            continue
        jump = _jump(trace, a, b, config, scratch)
        if jump is not None:
            out.append(jump)
            last_landing = jump.t_landing if jump.complete else math.inf
    return out


def _jump(trace: Trace, a: int, b: int, config: DetectorConfig, f: np.ndarray) -> JumpEvents | None:
    """The jump around free-fall run [a, b), or None when it lacks a push or a plausible flight.

    `f` is scratch space of the trace's length: the up-force is computed only over the window
    this jump reads (push, release and rest before it), so a long recording costs O(n), not
    O(n x jumps).
    """
    t, n = trace.t, len(trace)
    cut = config.lowpass_hz
    # take-off: the last push sample shortly before the free fall
    i_lo = int(np.searchsorted(t, t[a] - config.push_window))
    up = up_axis(trace, int(np.searchsorted(t, t[a] - 1.2)), int(np.searchsorted(t, t[a] - 0.45)))
    w0 = int(np.searchsorted(t, t[a] - config.push_window - config.max_push_time - config.rest_window))
    w1 = min(n, a + 1)
    f[w0:w1] = trace.accel[w0:w1] @ up
    high = (f[i_lo:a] >= config.push_g * G) | (trace.saturated[i_lo:a] & (f[i_lo:a] > 0))
    if not high.any():
        return None
    k = i_lo + int(np.flatnonzero(high)[-1])
    # the push must last: contiguous high samples ending at k
    p_lo = int(np.searchsorted(t, t[k] - config.max_push_time))
    seg = (f[p_lo:k + 1] >= config.push_g * G) | trace.saturated[p_lo:k + 1]
    not_high = np.flatnonzero(~seg)
    p_start = p_lo + (int(not_high[-1]) + 1 if len(not_high) else 0)
    if t[k] - t[p_start] + trace.dt < config.min_push:
        return None
    level = config.takeoff_level_g * G
    j = k + 1
    while j < a and f[j] >= level:
        j += 1
    if j >= n:
        return None
    y0 = min(f[k], config.accel_range_g * G) if trace.saturated[k] else f[k]
    t_takeoff = edge_time(t[j - 1], y0, t[j], f[j], level, 0.0, 2 * level, cut)

    # release: going back from the push start, where the force left the rest level
    r_lo = int(np.searchsorted(t, t[k] - config.max_push_time))
    rest_i0 = int(np.searchsorted(t, t[k] - config.max_push_time - config.rest_window))
    rest = float(np.median(f[rest_i0:max(r_lo, rest_i0 + 1)])) if r_lo > rest_i0 else G
    rel_level = rest + config.release_level_g * G
    below = np.flatnonzero(f[r_lo:p_start + 1] < rel_level)
    flags = []
    if len(below):
        r = r_lo + int(below[-1])
        t_release = edge_time(t[r], f[r], t[r + 1], f[r + 1], rel_level, rest,
                              2 * config.release_level_g * G, cut)
    else:
        t_release = math.nan
        flags.append(FLAG_AMBIGUOUS)

    # landing: the first sample after the free fall above the landing level
    land_level = config.landing_level_g * G
    m = b
    while m < n and trace.norm[m] < land_level:
        if t[m] - t[a] > config.max_flight:
            return None
        m += 1
    if m >= n:
        if t[n - 1] - t_takeoff < config.min_flight:
            return None
        t_landing = math.nan
        flags.append(FLAG_INCOMPLETE)
        m = -1
    else:
        y1 = min(trace.norm[m], config.accel_range_g * G)
        base = float(np.median(trace.norm[max(a, m - 4):m]))
        t_landing = landing_time(t[m - 1], trace.norm[m - 1], t[m], y1, bool(trace.saturated[m]),
                                 base, config.landing_step_g * G, land_level, cut)
        flight = t_landing - t_takeoff
        if not config.min_flight <= flight <= config.max_flight:
            return None

    end = m if m >= 0 else n - 1
    window = slice(max(0, r_lo - 1), min(n, end + 2))
    if trace.saturated[p_start:k + 1].any():
        flags.append(FLAG_SATURATED)
    if trace.gap_after[window].any():
        flags.append(FLAG_MISSING_SAMPLES)
    confidence = 1.0
    if trace.gap_after[max(0, j - 2):j + 1].any() or (m > 0 and trace.gap_after[m - 2:m + 1].any()):
        confidence *= 0.5          # a gap at an edge: the edge time is only bounded
    if math.isnan(t_release):
        confidence *= 0.8
    if confidence < 0.6:
        flags.append(FLAG_LOW_CONFIDENCE)
    return JumpEvents(t_release=t_release, t_takeoff=t_takeoff, t_landing=t_landing,
                      flags=tuple(flags), confidence=confidence, i_takeoff=k, i_landing=m)
