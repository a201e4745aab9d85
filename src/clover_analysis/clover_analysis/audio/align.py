"""Audio vs IMU: the clock offset (and drift) from matched jump events, and the side-by-side timing.

The camera's audio clock and the recording's stamps differ by an arbitrary offset and a small
rate error (tens of ppm). Every pairing of an audio take-off with an IMU take-off proposes an
offset; the one that matches the most jumps (take-offs within `tolerance`) wins, then a least
squares fit of t_imu = offset + (1 + drift) t_audio over the matched release, take-off and
landing times refines it (drift only with two or more jumps more than 1 s apart). Evenly spaced
jumps of which one instrument missed some can match equally well a whole jump off: reported as
`ambiguous`. The residual is what is left: the IMU's own timing error (150 Hz samples, filter latency) plus the audio's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clover_msgs_py.errors import OperationError

from ..errors import AnalysisError

EVENTS = ('t_release', 't_takeoff', 't_landing')


class AlignmentError(AnalysisError, OperationError):
    """No jump of the soundtrack matches a jump of the recording (exit status 1)."""


@dataclass(frozen=True)
class Alignment:
    """t_imu = offset + (1 + drift) t_audio, fitted on matched events."""

    offset: float          # s
    drift: float           # fraction (1e-6 = 1 ppm)
    residual_rms: float    # s
    residual_max: float    # s
    n_events: int
    pairs: tuple           # (audio index, imu index), 1-based jump numbers
    ambiguous: bool = False  # another offset (a whole jump away) matches as many jumps

    def to_imu(self, t_audio: float) -> float:
        """An audio time on the recording's clock [s]."""
        return self.offset + (1.0 + self.drift) * t_audio


def _match(audio, imu, offset: float, tolerance: float) -> list[tuple[int, int]]:
    pairs, used = [], set()
    for i, a in enumerate(audio):
        best, bj = tolerance, None
        for j, r in enumerate(imu):
            if j in used or not math.isfinite(r.t_takeoff):
                continue
            d = abs(r.t_takeoff - (a.t_takeoff + offset))
            if d <= best:
                best, bj = d, j
        if bj is not None:
            used.add(bj)
            pairs.append((i, bj))
    return pairs


def align(audio_jumps, imu_reports, tolerance: float = 0.03) -> Alignment:
    """Fit the clock relation from the jumps both instruments saw; AlignmentError if none."""
    audio = [a for a in audio_jumps if math.isfinite(a.t_takeoff)]
    imu = list(imu_reports)
    best = None
    tried = []
    for a in audio:
        for r in imu:
            if not math.isfinite(r.t_takeoff):
                continue
            off = r.t_takeoff - a.t_takeoff
            pairs = _match(audio, imu, off, tolerance)
            err = sum(abs(imu[j].t_takeoff - audio[i].t_takeoff - off) for i, j in pairs)
            key = (-len(pairs), err)
            tried.append((len(pairs), off))
            if best is None or key < best[0]:
                best = (key, off, pairs)
    if best is None or not best[2]:
        raise AlignmentError(f'no jump of the soundtrack ({len(audio)}) matches one of the '
                             f'recording ({len(imu)}) within {1e3 * tolerance:g} ms of a common offset')
    _key, off0, pairs = best
    ambiguous = any(n == len(pairs) and abs(o - off0) > 2 * tolerance for n, o in tried)
    ta, ti = [], []
    for i, j in pairs:
        for ev in EVENTS:
            x, y = getattr(audio[i], ev), getattr(imu[j], ev)
            if math.isfinite(x) and math.isfinite(y):
                ta.append(x)
                ti.append(y)
    ta, ti = np.array(ta), np.array(ti)
    span = ta.max() - ta.min() if len(ta) else 0.0
    if len(pairs) >= 2 and span > 1.0:
        # fit about the mean for conditioning (recording stamps are ~1.7e9 s)
        ma, mi = ta.mean(), ti.mean()
        slope, icpt = np.polyfit(ta - ma, ti - mi, 1)
        drift, offset = float(slope - 1.0), float(mi + icpt - slope * ma)
    else:
        drift, offset = 0.0, float(np.mean(ti - ta))
    res = ti - (offset + (1.0 + drift) * ta)
    return Alignment(offset=offset, drift=drift, residual_rms=float(np.sqrt(np.mean(res**2))),
                     residual_max=float(np.max(np.abs(res))), n_events=len(ta), ambiguous=ambiguous,
                     pairs=tuple((audio_jumps.index(audio[i]) + 1, j + 1) for i, j in pairs))


@dataclass(frozen=True)
class Comparison:
    """The alignment and each matched jump timed by both instruments."""

    path: str
    alignment: Alignment
    rows: tuple          # dicts: audio/imu index, times on the recording clock, flight times
    unmatched_audio: int
    unmatched_imu: int

    def to_dict(self) -> dict:
        """JSON-ready."""
        a = self.alignment
        return {'file': self.path, 'offset': a.offset, 'drift_ppm': a.drift * 1e6,
                'residual_rms': a.residual_rms, 'residual_max': a.residual_max,
                'n_events': a.n_events, 'ambiguous': a.ambiguous, 'jumps': list(self.rows),
                'unmatched_audio': self.unmatched_audio, 'unmatched_imu': self.unmatched_imu}

    def lines(self) -> list[str]:
        """Human-readable table."""
        a = self.alignment
        out = [f'audio {self.path}: offset {a.offset:.6f} s (t_imu = offset + (1 + drift) t_audio), '
               f'drift {a.drift * 1e6:+.1f} ppm, residual rms {1e3 * a.residual_rms:.2f} ms '
               f'(max {1e3 * a.residual_max:.2f}) over {a.n_events} events',
               f'{"imu#":>4} {"aud#":>4} {"takeoff imu s":>14} {"takeoff aud s":>14} '
               f'{"flight imu ms":>13} {"flight aud ms":>13} {"aud-imu ms":>10}']
        for r in self.rows:
            fi, fa = r['flight_time_imu'], r['flight_time_audio']
            d = (fa - fi) * 1e3 if math.isfinite(fi) and math.isfinite(fa) else math.nan
            out.append(f'{r["imu"]:>4} {r["audio"]:>4} {r["t_takeoff_imu"]:>14.4f} '
                       f'{r["t_takeoff_audio"]:>14.4f} {fi * 1e3:>13.1f} {fa * 1e3:>13.1f} {d:>10.2f}')
        if a.ambiguous:
            out.append('warning: another offset, a whole number of jumps away, matches as many '
                       'jumps (evenly spaced jumps, some heard by one instrument only): check the pairing')
        if self.unmatched_audio or self.unmatched_imu:
            out.append(f'unmatched: {self.unmatched_audio} audio jump(s), {self.unmatched_imu} IMU jump(s)')
        return out


def compare(path: str, audio_jumps, imu_reports, tolerance: float = 0.03) -> Comparison:
    """Align and tabulate (times on the recording's clock; flight times on each own clock)."""
    al = align(audio_jumps, imu_reports, tolerance)
    imu = list(imu_reports)
    rows = []
    for ai, ii in al.pairs:
        a, r = audio_jumps[ai - 1], imu[ii - 1]
        rows.append({'imu': ii, 'audio': ai,
                     **{f'{ev}_imu': float(getattr(r, ev)) for ev in EVENTS},
                     **{f'{ev}_audio': al.to_imu(getattr(a, ev)) for ev in EVENTS},
                     'flight_time_imu': float(r.flight_time),
                     'flight_time_audio': float(a.flight_time) * (1.0 + al.drift),
                     'audio_confidence': a.confidence})
    return Comparison(path=str(path), alignment=al, rows=tuple(rows),
                      unmatched_audio=len(audio_jumps) - len(rows), unmatched_imu=len(imu) - len(rows))


def compare_file(path, imu_reports, params_file=None, cfg=None) -> Comparison:
    """`clover analyze --audio`: time the WAV's jumps and compare them with the IMU's."""
    from ..detector import RobotFigures
    from . import AudioConfig, analyze_wav
    fig = RobotFigures.load(params_file)
    _audio, an = analyze_wav(path, cfg or AudioConfig.for_robot(fig.E_P, fig.m_T, fig.g), fig.g)
    if not an.jumps:
        raise AlignmentError(f'{path}: no jump found in the soundtrack')
    return compare(str(path), list(an.jumps), imu_reports)
