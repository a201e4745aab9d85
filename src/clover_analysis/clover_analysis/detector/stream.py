"""Streaming wrapper: feed samples one at a time or in batches; events come out once certain.

Incremental: a sample costs an append and one |a| test until a push candidate (|a| >= push_g
or clipped) appears; only then is the same pure detector as offline (jumps.push_runs +
jumps.evaluate) run, on the bounded window that candidate reads (HISTORY before it), at most
every RESCAN seconds of data, until the candidate is decided. So a report equals what the
offline analysis gives on the same samples. Take-off is emitted once the free fall is
confirmed and has lasted min_flight, landing and the report once `settle` followed the landing.
The sensor's range and filter over time come in with `sensor_event` (the robot's capture
start/end events, in any order relative to the samples: each keys the setting to its own time).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clover_msgs_py.contract.report import JumpReport

from .config import G, DetectorConfig
from .jumps import JumpEvents, evaluate, push_runs
from .report import RobotFigures, make_report
from .sensor import SensorSetting, SensorTimeline
from .signal import prepare

RESCAN = 0.02     # s of new data between two evaluations of an undecided candidate
TRIM_EVERY = 32   # samples between two trims of the buffer on feed()'s quiet path
MARGIN = 0.1      # s beyond a candidate's horizon (max_push_time + max_flight) before rejecting


@dataclass(frozen=True)
class DetectedEvent:
    """One detected event: kind ('latch_release', 'takeoff', 'landing'), time (ns), jump number."""
    kind: str
    time_ns: int
    jump: int
    report: JumpReport | None = None     # set on the landing (or incomplete) event


class StreamingDetector:
    """Incremental jump detection over a live IMU stream (stamps in ns, accel in m/s^2)."""

    def __init__(self, figures: RobotFigures, config: DetectorConfig = DetectorConfig()) -> None:
        self.figures, self.config = figures, config
        self._default = SensorSetting(-math.inf, config.accel_range_g, config.lowpass_hz)
        self._sensor_events: list[tuple[float, str]] = []
        self.sensor = SensorTimeline((self._default,))
        self._history = config.max_push_time + config.rest_window + 0.1
        self._cap = 4096
        self._st = np.zeros(self._cap, np.int64)
        self._acc = np.zeros((self._cap, 3))
        self._sat = np.zeros(self._cap, bool)
        self._lo = self._hi = 0               # live samples are [lo, hi)
        self._last_end = -math.inf            # s: landing of the last reported jump
        self._pending_from: float | None = None   # s: first push sample not yet decided
        self._last_scan = -math.inf           # s: data end at the last evaluation
        self._started: float | None = None    # take-off of the jump whose start events went out
        self.reports: list[JumpReport] = []
        self._untrimmed = 0                   # samples fed since the last _trim

    @property
    def state(self) -> str:
        """'in flight' (take-off reported, landing not yet), 'push candidate' (a push being
        decided) or 'waiting' (no candidate): for the node's /diagnostics."""
        if self._started is not None:
            return 'in flight'
        return 'push candidate' if self._pending_from is not None else 'waiting'

    def warm_up(self) -> None:
        """Build now what the first candidate needs (the edge fits' filtered-shape tables,
        edges._tables), not at the first jump (0.65 s there with scipy.signal's import, measured in
        the live node; numpy only since clover_model.biquad)."""
        from . import edges
        edges.landing(np.array([0.0, 0.01]), np.array([0.0, 1.0]), 0.0, 40.0, 0.1, self.config.lowpass_hz, 0.0)

    def sensor_event(self, time_ns: int, source: str) -> None:
        """A robot event (its time and TimeReference source); capture_start / capture_end change
        the sensor setting from that time on (SensorTimeline.from_events), others are ignored."""
        self._sensor_events.append((time_ns * 1e-9, source))
        self.sensor = SensorTimeline.from_events(self._sensor_events, self._default)

    def _clip(self) -> float:
        """Clip level (m/s^2) of the setting in force now: the newest one."""
        return 0.995 * self.sensor.settings[-1].limit

    def feed(self, stamp_ns: int, accel_xyz, saturated: bool = False) -> list[DetectedEvent]:
        """Add one sample; the events that became certain.

        While no candidate is pending (nearly all the time) in plain Python: the same append and
        |a| test as feed_many, in the same float operations, without numpy's per-call overhead
        (99 us -> ~10 us a sample, measured), and the buffer trimmed every TRIM_EVERY samples
        (trimming only forgets samples no later scan reads, so later results are the same)."""
        if self._pending_from is not None:
            return self.feed_many([stamp_ns], [accel_xyz], [saturated])
        ax, ay, az = (float(v) for v in accel_xyz)
        if self._hi + 1 > self._cap:
            self._append(np.array([stamp_ns], np.int64), np.array([[ax, ay, az]]), np.array([bool(saturated)]))
        else:
            i = self._hi
            self._st[i] = stamp_ns
            self._acc[i] = (ax, ay, az)
            self._sat[i] = bool(saturated)
            self._hi = i + 1
        c = self.config
        clip = self._clip()
        high = (math.sqrt(ax * ax + ay * ay + az * az) >= c.push_g * G or bool(saturated)
                or abs(ax) >= clip or abs(ay) >= clip or abs(az) >= clip)
        if high and stamp_ns * 1e-9 > self._last_end:
            self._pending_from = float(stamp_ns * 1e-9)
            return self._scan(final=False)
        self._untrimmed += 1
        if self._untrimmed >= TRIM_EVERY:
            self._trim()
        return []

    def feed_many(self, stamps_ns, accel, sat=None) -> list[DetectedEvent]:
        """Add a batch of samples; the events that became certain."""
        st = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        a = np.asarray(accel, dtype=float).reshape(-1, 3)
        s = np.zeros(len(st), bool) if sat is None else np.asarray(sat, dtype=bool).reshape(-1)
        if not len(st):
            return []
        self._append(st, a, s)
        if self._pending_from is None:
            c = self.config
            high = (np.linalg.norm(a, axis=1) >= c.push_g * G) | s | \
                (np.abs(a) >= self._clip()).any(axis=1)
            t = st * 1e-9
            cand = np.flatnonzero(high & (t > self._last_end))
            if len(cand):
                self._pending_from = float(t[cand[0]])
        return self._scan(final=False)

    def finish(self) -> list[DetectedEvent]:
        """End of stream: report a jump still in flight as incomplete."""
        return self._scan(final=True)

    # ---- buffer ------------------------------------------------------------------------------

    def _append(self, st, a, s) -> None:
        n = len(st)
        if self._hi + n > self._cap:
            live = self._hi - self._lo
            cap = max(self._cap, 2 * (live + n))
            for name in ('_st', '_acc', '_sat'):
                old = getattr(self, name)
                new = np.zeros((cap,) + old.shape[1:], old.dtype)
                new[:live] = old[self._lo:self._hi]
                setattr(self, name, new)
            self._lo, self._hi, self._cap = 0, live, cap
        self._st[self._hi:self._hi + n] = st
        self._acc[self._hi:self._hi + n] = a
        self._sat[self._hi:self._hi + n] = s
        self._hi += n

    def _trim(self) -> None:
        """Forget samples no undecided candidate can read."""
        self._untrimmed = 0
        t_end = self._st[self._hi - 1] * 1e-9
        keep = (self._pending_from if self._pending_from is not None else t_end) - self._history
        i = int(np.searchsorted(self._st[self._lo:self._hi], int(keep * 1e9)))
        self._lo += max(0, i - 1)

    # ---- detection ---------------------------------------------------------------------------

    def _scan(self, final: bool) -> list[DetectedEvent]:
        out: list[DetectedEvent] = []
        if self._pending_from is None or self._hi - self._lo < 4:
            self._trim()
            return out
        t_end = self._st[self._hi - 1] * 1e-9
        if not final and t_end - self._last_scan < RESCAN:
            return out
        self._last_scan = t_end
        c = self.config
        i0 = self._lo + int(np.searchsorted(self._st[self._lo:self._hi],
                                            int((self._pending_from - self._history) * 1e9)))
        trace = prepare(self._st[i0:self._hi], self._acc[i0:self._hi], self._sat[i0:self._hi], c, self.sensor)
        t_end = trace.t[-1]
        pending = None
        for a, b in push_runs(trace, c):
            ta = trace.t[a]
            if ta <= self._last_end or ta < self._pending_from - 1e-9:
                continue
            jump = evaluate(trace, a, b, c, self.figures)
            decided = final or t_end >= ta + c.max_push_time + c.max_flight + MARGIN
            if jump is None:
                if decided:
                    continue                  # not a jump, whatever follows
                pending = ta
                break
            if not final and (not jump.complete or t_end - jump.t_landing < c.settle):
                if t_end - jump.t_takeoff >= c.min_flight:
                    out += self._start_events(jump)
                pending = ta
                break
            out += self._start_events(jump)
            report = make_report(jump, self.figures, len(self.reports) + 1)
            self.reports.append(report)
            self._started = None
            if jump.complete:
                out.append(DetectedEvent('landing', _ns(jump.t_landing), report.index, report))
                self._last_end = jump.t_landing
            else:
                out.append(DetectedEvent('incomplete', _ns(jump.t_takeoff), report.index, report))
                self._last_end = math.inf
        self._pending_from = pending
        if pending is None:
            # a push sample after the last decision that is not part of a decided run
            st = self._st[i0:self._hi] * 1e-9
            later = st > max(self._last_end, trace.t[-1] - c.min_push - 2 * trace.dt)
            if later.any():
                a = self._acc[i0:self._hi][later]
                high = ((np.linalg.norm(a, axis=1) >= c.push_g * G) | self._sat[i0:self._hi][later]
                        | (np.abs(a) >= self._clip()).any(axis=1))
                if high.any() and not final:
                    self._pending_from = float(st[later][np.argmax(high)])
        self._trim()
        return out

    def _start_events(self, jump: JumpEvents) -> list[DetectedEvent]:
        if self._started is not None and abs(self._started - jump.t_takeoff) < 1e-9:
            return []
        self._started = jump.t_takeoff
        k = len(self.reports) + 1
        ev = []
        if math.isfinite(jump.t_release):
            ev.append(DetectedEvent('latch_release', _ns(jump.t_release), k))
        ev.append(DetectedEvent('takeoff', _ns(jump.t_takeoff), k))
        return ev


def _ns(t: float) -> int:
    return int(round(t * 1e9))
