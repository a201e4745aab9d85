"""The jump-capture mode (docs/firmware.md "Jump capture", docs/protocol.md IMU_ACCEL), on bytes
alone against every robot: from ARM to landing the BNO055 runs ACCONLY at 16 g / 250 Hz, its
500 samples/s in IMU_ACCEL frames, announced by CAPTURE_START / CAPTURE_END at the first sample
of each mode; back to NDOF fusion at 100 Hz after landing, DISARM and ESTOP. A switch goes
through CONFIG (19 ms in, 7 ms out: datasheet table 3-6) and the samples stop meanwhile.
"""
from __future__ import annotations

import struct
import time

import pytest

from . import wire

pytestmark = pytest.mark.process

E, S = wire.EVENT, wire.STATE
G_LSB = 980.665                     # 1 g in the wire's 0.01 m/s^2
CAPTURE_PERIOD_US = 2000            # ACCONLY at 250 Hz bandwidth: 500 Hz (twice the bandwidth)
FUSION_PERIOD_US = 10000            # NDOF: 100 Hz (table 3-14)
SWITCH_MIN_US = 19000 + 7000        # any mode -> CONFIG -> any mode (table 3-6)
U32 = 1 << 32


def _event(link, kind, mark, robot_s=10.0):
    return link.wait_robot(lambda r: r.name == 'EVENT' and r.f['kind'] == E[kind], robot_s, since=mark)


def _after(a: int, b: int) -> int:
    """b - a on the uint32 MCU clock (us), signed."""
    d = (b - a) % U32
    return d - U32 if d >= U32 // 2 else d


def _fusion_running(link, mark):
    """Wait until fusion samples stream (a few, so the last before a switch is seen)."""
    link.wait_robot(lambda r: r.name == 'IMU' and len(link.frames('IMU', mark)) >= 5, 2.0, since=mark)


def _capture_samples(link, mark, end=None):
    return [s for r in link.rx[mark:end] if r.name == 'IMU_ACCEL' for s in wire.accel_samples(r.f)]


def _fusion_stamps(link, mark, end=None):
    return [r.f['t_us'] for r in link.rx[mark:end] if r.name == 'IMU']


def _check_capture_window(link, mark, start, end):
    """Between CAPTURE_START and CAPTURE_END: only capture samples, at the chip's 500 Hz, each
    once, the first at CAPTURE_START's time; the switches' gaps within table 3-6 and a few
    periods; back in fusion at 100 Hz from CAPTURE_END's time."""
    t0, t1 = start.f['t_us'], end.f['t_us']
    assert start.f['value'] == 16 and end.f['value'] == 4          # the range in force, g
    cap = _capture_samples(link, mark)
    fus = _fusion_stamps(link, mark)
    inside = [s for s in cap if _after(t0, s[0]) >= 0 and _after(s[0], t1) > 0]
    assert inside and inside[0][0] == t0 and len(inside) == len(cap)   # every capture sample inside
    assert not [t for t in fus if _after(t0, t) >= 0 and _after(t, t1) > 0]   # no fusion frame inside
    stamps = [s[0] for s in inside]
    d = [_after(a, b) for a, b in zip(stamps, stamps[1:])]
    assert min(d) > CAPTURE_PERIOD_US * 0.7                        # never a repeat published as new
    mean = sum(d) / len(d)
    assert abs(mean - CAPTURE_PERIOD_US) <= 0.011 * CAPTURE_PERIOD_US   # the chip's 500 Hz (+-1 %)
    span = _after(stamps[0], stamps[-1])
    assert len(inside) >= 0.97 * span / CAPTURE_PERIOD_US          # at most 3 % not published
    keys = [s[1:4] for s in inside]
    assert sum(a == b for a, b in zip(keys, keys[1:])) <= 0.01 * len(keys)   # noise: rare equal pairs
    # the switch into capture: the last fusion sample before, the first capture sample after
    before = [t for t in fus if _after(t, t0) > 0]
    gap_in = _after(before[-1], t0)
    assert SWITCH_MIN_US <= gap_in <= SWITCH_MIN_US + FUSION_PERIOD_US + 8 * CAPTURE_PERIOD_US, gap_in
    # back to fusion: the first IMU frame at CAPTURE_END's time, then 100 Hz
    after = [t for t in fus if _after(t1, t) >= 0]
    assert after and after[0] == t1
    gap_out = _after(stamps[-1], t1)
    assert SWITCH_MIN_US <= gap_out <= SWITCH_MIN_US + 4 * FUSION_PERIOD_US, gap_out
    return inside, gap_in, gap_out


def _arm_into_capture(link):
    """Heartbeats on, the fusion stream at 100 Hz, ARM: (the mark before the stream, CAPTURE_START)."""
    link.heartbeats(0.1)
    mark = link.mark()
    assert link.result('STREAM', 100, 7) == 'OK'
    _fusion_running(link, mark)
    assert link.result('ARM') == 'OK'
    return mark, _event(link, 'CAPTURE_START', mark, 2.0)


def test_capture_from_arm_to_landing_unclipped_at_500hz(robot):
    link = robot.link
    mark, start = _arm_into_capture(link)
    pmark = link.mark()
    ack = link.command('GET_PARAM', wire.PARAM['ACCEL_RANGE_G'])
    assert link.param_reply(ack.f['cmd_id'], pmark)['value'] == 16.0        # the range in force
    assert link.result('REEL_WIND', 1000, 20000) == 'OK'
    land = _event(link, 'LANDING', mark)
    end = _event(link, 'CAPTURE_END', mark, 2.0)
    # CAPTURE_END comes after the landing's hold (300 ms of rebounds captured too)
    assert 300_000 <= _after(land.f['t_us'], end.f['t_us']) <= 300_000 + 60_000 + SWITCH_MIN_US
    link.wait_robot(lambda r: r.name == 'IMU' and _after(end.f['t_us'], r.f['t_us']) > 500_000, 3.0, since=mark)
    inside, gap_in, gap_out = _check_capture_window(link, mark, start, end)
    # the range: the push and the landing exceed the fusion mode's 4 g, unclipped below 16 g
    unclipped = [s for s in inside if 4 * G_LSB < max(map(abs, s[1:4])) < 15.9 * G_LSB and not s[4]]
    assert unclipped, max(max(map(abs, s[1:4])) for s in inside) / G_LSB
    assert all(s[4] for s in inside if max(map(abs, s[1:4])) >= 16 * G_LSB - 1)   # the 16 g clip is flagged
    # after the landing: fusion at 100 Hz again
    fus = [t for t in _fusion_stamps(link, mark) if _after(end.f['t_us'], t) >= 0]
    d = [_after(a, b) for a, b in zip(fus, fus[1:])]
    assert abs(sum(d) / len(d) - FUSION_PERIOD_US) <= 0.011 * FUSION_PERIOD_US and max(d) < 1.5 * FUSION_PERIOD_US
    assert not [r for r in link.rx[mark:] if r.name == 'IMU_AUX'
                and _after(start.f['t_us'], r.f['t_us']) > 0 and _after(r.f['t_us'], end.f['t_us']) > 0]
    # the link budget (docs/protocol.md): what the robot sent during the capture, in bytes on the
    # wire (type, seq, payload, CRC-32, COBS byte, delimiter) per second of its clock
    i0 = next(i for i, r in enumerate(link.rx) if r is start)
    i1 = next(i for i, r in enumerate(link.rx) if r is end)
    sizes = {name: struct.calcsize('<' + fmt) + 8 for name, fmt in wire.LAYOUTS.values()}
    rate = sum(sizes[r.name] for r in link.rx[i0:i1]) / (_after(start.f['t_us'], end.f['t_us']) / 1e6)
    assert rate < 0.75 * 11520, rate                               # 115200 baud 8N1: 11.52 kB/s
    print(f'{robot.kind}: {len(inside)} capture samples, gaps {gap_in / 1e3:.1f} / {gap_out / 1e3:.1f} ms, '
          f'{rate:.0f} B/s robot -> PC during the capture')


@pytest.mark.parametrize('stop', ['DISARM', 'ESTOP'])
def test_disarm_and_estop_end_the_capture(robot, stop):
    link = robot.link
    mark, start = _arm_into_capture(link)
    link.wait_robot(lambda r: r.name == 'IMU_ACCEL' and _after(start.f['t_us'], r.f['t_us']) > 200_000, 2.0,
                    since=mark)
    cmd = link.mark()
    # a HEARTBEAT written just before the command: its echo's mcu_rx_us is the robot's clock at
    # most one frame before the command arrived (a heartbeat after the ACK came a PC round trip
    # late: 5+ ms at load 7)
    echo_pc = time.monotonic_ns()
    link.send('HEARTBEAT', echo_pc)
    assert link.result(stop) == 'OK'
    echo = link.wait(lambda r: r.name == 'TIME_ECHO' and r.f['pc_time_ns'] == echo_pc, 2.0, since=cmd).f
    end = _event(link, 'CAPTURE_END', cmd, 2.0)
    # the switch began at the command: 19 ms + 7 ms at least, a few fusion periods at most
    dt = _after(echo['mcu_rx_us'], end.f['t_us'])
    assert SWITCH_MIN_US - 5000 <= dt <= SWITCH_MIN_US + 4 * FUSION_PERIOD_US, dt
    link.wait_robot(lambda r: r.name == 'IMU' and _after(end.f['t_us'], r.f['t_us']) > 300_000, 3.0, since=mark)
    _check_capture_window(link, mark, start, end)
    assert not [r for r in link.rx[link.rx.index(end):] if r.name == 'IMU_ACCEL'
                and _after(end.f['t_us'], r.f['t_us']) >= 0]
    assert link.status()['state'] == (S['IDLE'] if stop == 'DISARM' else S['FAULT'])
