"""Issues 11 and 25: the detector scored on three sources of jumps, each reported separately.

* ours: clover_sim.domain's domain-randomised sessions (300 jumps, handling between them), on three
  seed sets (0-99, 100-199, 200-299: at 100 Hz a p95 is the 4th-5th worst of ~90 jumps, and the
  sets differ by more than most changes, 7.0-11.4 ms);
* gen2: the independent generator of this directory (gen2.py: two bodies, Hunt-Crossley ground,
  a chip on its own clock), 300 jumps each at 100-200 Hz on three campaign seeds (25, 26, 27), with held samples (a 100 Hz chip read
  at 1.2-1.6x its rate, stamped at the read), and in the jump-capture mode (ACCONLY 16 g / 250 Hz
  at 500 Hz around each jump, 100 Hz NDOF between, the switches as robot events: the detector
  reads them as its SensorTimeline);
* outside: the recordings in ../shared/outside-imu (skipped where that directory is absent).

Every set: all jumps found, none false; |flight-time error| median / p95 per rate within limits
set just above what was measured (docs/analysis.md, 'Measured accuracy'), so a regression to the
old outside-set errors (median 5.6 ms, p95 16.8 ms) fails here. Each report carries bounds.
"""
import json
import math
import os
import sys

import numpy as np
import pytest

from clover_msgs_py.contract.report import FLAG_IMPRECISE, IMPRECISE_BOUND
from clover_analysis.detector import DetectorConfig, RobotFigures, SensorTimeline, analyze_arrays
from clover_sim.domain import generate

sys.path.insert(0, os.path.dirname(__file__))
import gen2  # noqa: E402

pytestmark = pytest.mark.slow

FIG = RobotFigures.load()
MATCH = 0.1        # s: a report belongs to the true jump whose take-off is this close
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..')
# the project root's ../shared (a clone beside it), or the shared directory of a worktree two deep
OUTSIDE = os.environ.get('CLOVER_OUTSIDE_IMU') or next(
    (p for p in (os.path.join(ROOT, '..', 'shared', 'outside-imu'), os.path.join(ROOT, '..', '..', 'shared', 'outside-imu'))
     if os.path.isdir(p)), '')


def _score(sessions, config=DetectorConfig()):
    """rows (rate, flight error, efficiency error or nan, bound, report), missing, false."""
    rows, missing, false = [], 0, 0
    for rate, stamps, accel, truth, *events in sessions:
        sensor = SensorTimeline.from_events(events[0]) if events else None
        reps = analyze_arrays(stamps, accel, None, FIG, config, sensor)
        used = set()
        for t_off, tof, eff in truth:
            hit = [i for i, r in enumerate(reps) if abs(r.t_takeoff - t_off) < MATCH]
            if not hit:
                missing += 1
                continue
            r = reps[hit[0]]
            used.add(hit[0])
            rows.append((rate, r.flight_time - tof, r.efficiency - eff, r.flight_time_bound, r))
        false += len(reps) - len(used)
    return rows, missing, false


def _ours(first=0):
    out = []
    for seed in range(first, first + 100):
        s = generate(seed)
        out.append((s.imu_rate, s.stamps_ns, s.accel,
                    [(tj.t_takeoff, tj.flight_time, tj.efficiency) for tj in s.jumps]))
    return out


def _gen2(seed=25, **kw):
    return [(s.rate, s.stamps_ns, s.accel, [(tj.t_takeoff, tj.flight_time, math.nan) for tj in s.jumps])
            for s in gen2.campaign(100, seed=seed, **kw)]


SETS = {
    'ours': (_ours, DetectorConfig()),
    'ours_100': (lambda: _ours(100), DetectorConfig()),
    'ours_200': (lambda: _ours(200), DetectorConfig()),
    'gen2': (lambda: _gen2(), DetectorConfig()),
    'gen2_26': (lambda: _gen2(26), DetectorConfig()),
    'gen2_27': (lambda: _gen2(27), DetectorConfig()),
    'gen2_held': (lambda: _gen2(rates=(100.0,), read_ratio=(1.2, 1.6)), DetectorConfig()),
    'gen2_capture': (lambda: [(500.0, s.stamps_ns, s.accel, [(tj.t_takeoff, tj.flight_time, math.nan) for tj in s.jumps],
                               s.events) for s in gen2.campaign(100, seed=25, rates=(100.0,), capture=True)],
                     DetectorConfig()),
}
_cache = {}


def scored(name):
    if name not in _cache:
        make, config = SETS[name]
        _cache[name] = _score(make(), config)
    return _cache[name]


@pytest.mark.parametrize('name', list(SETS))
def test_every_jump_found_none_false(name):
    rows, missing, false = scored(name)
    assert len(rows) + missing >= 297, len(rows) + missing
    assert missing == 0 and false == 0, (missing, false)


# (set, rate, median, p95) in s: just above the figures measured (docs/analysis.md, 300 jumps per set),
# never above issue 25's targets where they are met (median 3 / p95 8 ms at 100 Hz and with held samples,
# median 2 / p95 5 ms at 150-200 Hz; capture 0.5 / 1.5); not met, the figure measured + ~8 %: gen2 100 Hz
# (p95 target 8), ours seeds 100-199 (100 Hz median 3.26, 150 Hz 2.05: targets 3 / 2), ours seeds 200-299
# (100 Hz 3.01 / 11.43, 150 Hz median 2.14). Ours 100 Hz measured 2.99 / 7.43, held 2.39 / 7.77 ms (session 7:
# a take-off in a gap spans the gap; chance repeats kept on the chip's grid): at the targets. The other seed
# sets (session 9): ours 100-199 100 / 150 / 200 Hz 3.26 / 7.04, 2.05 / 4.45, 1.14 / 2.84; 200-299 3.01 / 11.43,
# 2.14 / 3.86, 1.19 / 3.02; gen2 26: 1.99 / 5.72, 1.53 / 4.05, 1.11 / 3.36; gen2 27: 2.59 / 6.83, 1.36 / 4.48,
# 0.83 / 3.47 ms
LIMITS = [('ours', 100.0, 3.0e-3, 8.0e-3), ('ours', 150.0, 2.2e-3, 3.9e-3), ('ours', 200.0, 1.35e-3, 3.3e-3),
          ('ours_100', 100.0, 3.5e-3, 8.0e-3), ('ours_100', 150.0, 2.2e-3, 4.8e-3),
          ('ours_100', 200.0, 1.35e-3, 3.1e-3),
          ('ours_200', 100.0, 3.25e-3, 12.4e-3), ('ours_200', 150.0, 2.3e-3, 4.2e-3),
          ('ours_200', 200.0, 1.35e-3, 3.3e-3),
          ('gen2', 100.0, 2.4e-3, 8.9e-3), ('gen2', 150.0, 1.7e-3, 4.1e-3), ('gen2', 200.0, 1.35e-3, 4.9e-3),
          ('gen2_26', 100.0, 2.2e-3, 6.2e-3), ('gen2_26', 150.0, 1.7e-3, 4.4e-3),
          ('gen2_26', 200.0, 1.25e-3, 3.7e-3),
          ('gen2_27', 100.0, 2.8e-3, 7.4e-3), ('gen2_27', 150.0, 1.5e-3, 4.9e-3),
          ('gen2_27', 200.0, 0.95e-3, 3.8e-3),
          ('gen2_held', 100.0, 2.6e-3, 8.0e-3),
          ('gen2_capture', 500.0, 0.3e-3, 0.9e-3)]   # measured 0.25 / 0.78 ms


@pytest.mark.parametrize('name, rate, med, p95', LIMITS)
def test_flight_time_error(name, rate, med, p95):
    ft = np.abs([r[1] for r in scored(name)[0] if r[0] == rate])
    assert len(ft) >= 50, len(ft)
    print(f'{name} {rate:.0f} Hz: {len(ft)} jumps, |flight error| median {1e3 * np.median(ft):.2f} ms, '
          f'p95 {1e3 * np.percentile(ft, 95):.2f} ms, max {1e3 * ft.max():.2f} ms')
    assert np.median(ft) <= med and np.percentile(ft, 95) <= p95, (np.median(ft), np.percentile(ft, 95))


@pytest.mark.parametrize('name', list(SETS))
def test_every_report_carries_its_bounds(name):
    rows = scored(name)[0]
    for _, _, _, bound, r in rows:
        assert 0 < r.takeoff_bound and 0 < r.landing_bound
        assert r.flight_time_bound == pytest.approx(r.takeoff_bound + r.landing_bound)
        assert r.v0_low < r.v0 < r.v0_high and r.efficiency_low < r.efficiency < r.efficiency_high
        assert (FLAG_IMPRECISE in r.flags) == (bound > IMPRECISE_BOUND)


@pytest.mark.parametrize('name', ['ours', 'ours_100', 'ours_200', 'gen2', 'gen2_26', 'gen2_27', 'gen2_held'])
def test_the_100hz_bound_covers_both_readings_of_the_push_end(name):
    # at 100 Hz one or two samples lie on the push's end: a short fall then the stopper's ringing (ours, late)
    # and a long fade (gen2, early) fit them alike, so the take-off's bound spans both (edges.takeoff); the
    # bound's purpose is to contain the error: at least 9 jumps in 10 on every set (measured 0.91-0.99;
    # 0.62-0.87 before the fade was in the bound)
    rows = [r for r in scored(name)[0] if r[0] == 100.0]
    cover = float(np.mean([abs(r[1]) <= r[3] for r in rows]))
    print(f'{name} 100 Hz: {len(rows)} jumps, flight bound covers {cover:.2f}')
    assert len(rows) >= 50 and cover >= 0.9, cover


def test_efficiency_error_ours():
    eff = np.abs([r[2] for r in scored('ours')[0] if r[0] >= 150.0])
    assert np.percentile(eff, 95) <= 0.012 and eff.max() <= 0.02, (np.percentile(eff, 95), eff.max())


def test_release_times():
    s = generate(3)
    reps = analyze_arrays(s.stamps_ns, s.accel, None, FIG)
    rel = [abs(r.t_release - tj.t_release) for tj in s.jumps for r in reps if abs(r.t_takeoff - tj.t_takeoff) < MATCH]
    assert len(rel) == len(s.jumps) and max(rel) <= 10e-3, rel


@pytest.mark.skipif(not os.path.isdir(OUTSIDE), reason='no outside-imu recordings here')
def test_outside_recordings():
    from clover_analysis.analyze_cli import analyze_file
    truth = json.load(open(os.path.join(OUTSIDE, 'truth.json')))
    errs, false = [], 0
    for name, jumps in sorted(truth.items()):
        _, reps, _ = analyze_file(os.path.join(OUTSIDE, name))
        used = set()
        for tj in jumps:
            hit = [i for i, r in enumerate(reps) if abs(r.t_takeoff - tj['t_off']) < 0.05]
            assert hit, (name, tj)
            used.add(hit[0])
            errs.append(abs(reps[hit[0]].flight_time - tj['tof']))
        false += len(reps) - len(used)
    a = np.sort(errs)
    print(f'outside: {len(a)} jumps, median {1e3 * np.median(a):.2f} ms, max {1e3 * a[-1]:.2f} ms')
    assert len(a) == 12 and false == 0
    assert np.median(a) <= 2.0e-3 and a[min(len(a) - 1, int(round(0.95 * (len(a) - 1))))] <= 5e-3 and a[-1] <= 6e-3


def test_thirty_minutes_of_handling_only_no_jump():
    total = 0.0
    for seed in range(6):
        s = generate(1000 + seed, jumps=0, handling_only_s=305.0)
        total += s.duration
        kinds = {k for k, _, _ in s.handling}
        assert analyze_arrays(s.stamps_ns, s.accel, None, FIG) == [], (seed, kinds)
    assert total >= 1800.0, total
