"""`clover session`'s pure parts (statistics: src/clover_analysis/test/test_series.py): the repeat rule, the state file, the report from files."""
import json
import math

import numpy as np
import pytest

from clover_bringup.session.state import (Attempt, SessionState, SessionStateError, decide, judge,
                                           problems)
from clover_msgs_py.contract.report import JumpReport

from synth import arrays, synthesized, write_mcap

from ..ros_harness import clover_here

pytestmark = pytest.mark.slow


def _report(flags=(), flight=0.59):
    return JumpReport(t_release=1.0, t_takeoff=1.1, t_landing=1.1 + flight, flight_time=flight, v0=2.9,
                      apex=0.43, E_K=0.1, E_P=0.16, efficiency=0.63, flags=tuple(flags))


# ---------------------------------------------------------------- the repeat rule

def test_judge_saturated_is_normal_other_flags_are_not():
    assert judge(_report(('saturated',))) == 'ok'
    assert judge(_report(('saturated', 'missing_samples'))) == 'flagged'
    assert problems(_report(('saturated', 'missing_samples', 'low_confidence'))) == ['missing_samples', 'low_confidence']
    assert judge(_report(('incomplete',), flight=math.nan)) == 'flagged'
    assert judge(_report((), flight=math.nan)) == 'flagged'              # no flight time is no result
    assert judge(None) == 'failed'


def test_decide_repeats_up_to_the_limit_with_yes_then_keeps():
    assert decide('ok', 0, 2, True) == 'next'
    assert [decide('flagged', k, 2, True) for k in range(4)] == ['repeat', 'repeat', 'keep', 'keep']
    assert decide('failed', 0, 0, True) == 'keep'
    assert decide('flagged', 5, 2, False, 'r') == 'repeat'                  # the operator has no limit
    assert decide('flagged', 0, 2, False, 'Keep') == 'keep'
    assert decide('failed', 0, 2, False, 's') == 'stop'
    assert decide('flagged', 0, 2, False, 'x') == 'invalid'
    with pytest.raises(ValueError):
        decide('flagged', 0, 2, False, None)
    with pytest.raises(ValueError):
        decide('weird', 0, 2, True)


# ---------------------------------------------------------------- the state file

def test_state_round_trip_and_resume_bookkeeping(tmp_path):
    s = SessionState(planned=3, options={'yes': True}, started='2026-01-01T00:00:00Z')
    assert s.next_part() == 'recording-001'
    s.attempts += [Attempt(1, 'recording-001', 'ok', 'next', t_takeoff=10.0, flight_time=0.59),
                   Attempt(2, 'recording-001', 'flagged', 'repeat', 'missing_samples', t_takeoff=15.0),
                   Attempt(2, 'recording-001', 'interrupted', '', 'interrupted by the operator')]
    s.status = 'interrupted'
    s.save(tmp_path)
    assert not list(tmp_path.glob('*.tmp'))
    doc = json.loads((tmp_path / 'session.json').read_text())          # plain JSON: NaN written as null
    assert doc['attempts'][2]['t_takeoff'] is None
    r = SessionState.load(tmp_path)
    assert r.planned == 3 and r.status == 'interrupted' and r.parts == ['recording-001']
    assert math.isnan(r.attempts[2].t_takeoff) and r.attempts[0].t_takeoff == 10.0
    assert r.slots_done() == 1 and r.current_slot() == 2 and r.repeats_of(2) == 1 and not r.finished()
    assert r.next_part() == 'recording-002'                        # a resumed run: a new part
    r.attempts.append(Attempt(2, 'recording-002', 'flagged', 'keep'))
    r.attempts.append(Attempt(3, 'recording-002', 'ok', 'next'))
    assert r.finished()


def test_state_errors_are_clear(tmp_path):
    with pytest.raises(SessionStateError, match='no session state'):
        SessionState.load(tmp_path)
    (tmp_path / 'session.json').write_text('{"version": 1')
    with pytest.raises(SessionStateError, match='unreadable'):
        SessionState.load(tmp_path)
    (tmp_path / 'session.json').write_text('{"version": 99, "planned": 3}')
    with pytest.raises(SessionStateError, match='not a version-1'):
        SessionState.load(tmp_path)


# ---------------------------------------------------------------- the report from recordings alone

def test_report_from_recordings_alone(tmp_path):
    """Two parts written from synthesized IMU (no ROS): the report's numbers are the detector's
    on the same arrays, the flagged jump (dropped samples) is listed and left out."""
    from clover_analysis.detector import analyze_arrays
    import clover_model as model
    # seed 34: two jumps the detector judges ok (asserted below); at 150 Hz about half of the
    # synthesized jumps carry a flight bound over 5 ms and are flagged imprecise (docs/analysis.md)
    good = arrays(synthesized(2, seed=34))
    bad = arrays(synthesized(1, seed=22), drop=0.08, seed=5)
    write_mcap(tmp_path / 'recording-001', good[0], good[1])          # a rosbag2 bag directory
    write_mcap(tmp_path / 'recording-002.mcap', bad[0], bad[1])     # an old session's bare file
    expected = analyze_arrays(good[0], good[1]) + analyze_arrays(bad[0], bad[1])
    assert [judge(e) for e in expected] == ['ok', 'ok', 'flagged'], [r.flags for r in expected]
    r = clover_here('session', 'report', str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / 'report.json').read_text())
    for name in ('report.md', 'per_jump.png', 'model_curves.png', 'imu_traces.png'):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert [j['outcome'] for j in doc['jumps']] == ['ok', 'ok', 'flagged']
    assert [p['name'] for p in doc['parts']] == ['recording-001', 'recording-002.mcap']
    assert 'missing_samples' in doc['jumps'][2]['problems']
    for j, e in zip(doc['jumps'], expected):
        for key in ('t_release', 't_takeoff', 't_landing', 'flight_time', 'v0', 'efficiency'):
            assert j[key] == getattr(e, key), key
        assert j['live'] is None                        # nothing live in these files
    ft = [e.flight_time for e in expected[:2]]
    st = doc['statistics']['flight_time']
    assert st['n'] == 2 and st['mean'] == pytest.approx(np.mean(ft)) and st['sd'] == pytest.approx(np.std(ft, ddof=1))
    params = model.load_params(None)
    # mu_c: the model's take-off speed = the mean measured v0 (the paper's identification)
    v0 = np.mean([e.v0 for e in expected[:2]])
    assert doc['mu_c']['mu_c'] == pytest.approx(model.fit_friction(params, 2 * v0 / params.g).mu_c, rel=1e-6)
    assert model.simulate_jump(params.replace(mu_c=doc['mu_c']['mu_c'])).v0 == pytest.approx(v0, abs=1e-5)
    assert doc['status'] == 'rebuilt from the recordings' and doc['attempts'] is None
    md = (tmp_path / 'report.md').read_text()
    assert '| 3 |' in md and 'missing_samples' in md and 'mu_C = ' in md
    # the same files give the same report (seeded bootstrap)
    assert clover_here('session', 'report', str(tmp_path)).returncode == 0
    assert json.loads((tmp_path / 'report.json').read_text()) == doc


def test_report_of_an_empty_directory_is_an_error(tmp_path):
    r = clover_here('session', 'report', str(tmp_path))
    assert r.returncode == 2 and 'no recording' in r.stderr and 'Traceback' not in r.stderr
    r = clover_here('session')
    assert r.returncode == 2 and '--jumps' in r.stderr
