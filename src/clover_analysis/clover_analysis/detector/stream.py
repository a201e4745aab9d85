"""Streaming wrapper: feed samples one at a time or in batches; events come out once certain.

Detection runs on a bounded buffer of recent samples (the same pure detector as offline), so a
report equals what the offline analysis gives on the same samples. Take-off is certain once the
free fall has lasted min_flight, landing once `settle` seconds followed it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clover_msgs_py.contract.report import JumpReport

from .config import DetectorConfig
from .jumps import JumpEvents, detect
from .report import RobotFigures, make_report
from .signal import prepare

HISTORY = 3.0     # s of samples kept before a candidate (rest level, up axis, release)


@dataclass(frozen=True)
class Event:
    """One detected event: kind ('latch_release', 'takeoff', 'landing'), time (ns), jump number."""
    kind: str
    time_ns: int
    jump: int
    report: JumpReport | None = None     # set on the landing (or incomplete) event


class StreamingDetector:
    """Incremental jump detection over a live IMU stream (stamps in ns, accel in m/s^2)."""

    def __init__(self, figures: RobotFigures, config: DetectorConfig = DetectorConfig()) -> None:
        self.figures, self.config = figures, config
        self._stamps: list[int] = []
        self._accel: list[tuple[float, float, float]] = []
        self._sat: list[bool] = []
        self._done_until = -math.inf      # s: everything up to here is reported
        self._pending: JumpEvents | None = None
        self.reports: list[JumpReport] = []

    def feed(self, stamp_ns: int, accel_xyz, saturated: bool = False) -> list[Event]:
        """Add one sample; the events that became certain."""
        return self.feed_many([stamp_ns], [accel_xyz], [saturated])

    def feed_many(self, stamps_ns, accel, sat=None) -> list[Event]:
        """Add a batch of samples; the events that became certain."""
        n = len(stamps_ns)
        self._stamps.extend(int(s) for s in stamps_ns)
        self._accel.extend(tuple(map(float, a)) for a in accel)
        self._sat.extend(bool(x) for x in (sat if sat is not None else [False] * n))
        return self._scan(final=False)

    def finish(self) -> list[Event]:
        """End of stream: report a jump still in flight as incomplete."""
        return self._scan(final=True)

    def _scan(self, final: bool) -> list[Event]:
        if len(self._stamps) < 4:
            return []
        trace = prepare(self._stamps, self._accel, self._sat, self.config)
        t_end = trace.t[-1]
        out: list[Event] = []
        for jump in detect(trace, self.config, self.figures):
            if jump.t_takeoff <= self._done_until:
                continue
            if not jump.complete and not final:
                if t_end - jump.t_takeoff >= self.config.min_flight and self._pending is None:
                    self._pending = jump
                    out += self._start_events(jump)
                break
            if jump.complete and t_end - jump.t_landing < self.config.settle and not final:
                if self._pending is None:
                    self._pending = jump
                    out += self._start_events(jump)
                break
            if self._pending is None:
                out += self._start_events(jump)
            self._pending = None
            report = make_report(jump, self.figures, len(self.reports) + 1)
            self.reports.append(report)
            end = jump.t_landing if jump.complete else jump.t_takeoff
            out.append(Event('landing' if jump.complete else 'incomplete',
                             _ns(end), report.index, report))
            self._done_until = end if jump.complete else math.inf
        self._trim(trace.t)
        return out

    def _start_events(self, jump: JumpEvents) -> list[Event]:
        k = len(self.reports) + 1
        ev = []
        if math.isfinite(jump.t_release):
            ev.append(Event('latch_release', _ns(jump.t_release), k))
        ev.append(Event('takeoff', _ns(jump.t_takeoff), k))
        return ev

    def _trim(self, t: np.ndarray) -> None:
        """Drop samples no future jump can need (history before the oldest open candidate)."""
        if self._pending is not None:
            keep_from = self._pending.t_takeoff - HISTORY
        else:
            keep_from = t[-1] - HISTORY - self.config.max_flight
        i = int(np.searchsorted(t, keep_from))
        if i > 0 and i > len(t) // 2:
            del self._stamps[:i], self._accel[:i], self._sat[:i]


def _ns(t: float) -> int:
    return int(round(t * 1e9))
