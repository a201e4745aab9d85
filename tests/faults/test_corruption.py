"""Fault campaign, line damage: bit flips and byte drops together on the robot -> PC direction,
at 1e-3 and 1e-2 (per bit / per byte), FRAMES frames of stream each (30 s at the chip's 100 Hz).

Checked: no corrupted sample is ever published (every published IMU sample is, field for field,
one the sim sent: --tx-log), and the driver's counters agree with the sim's injected counts.
"""
import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Imu

from clover_msgs_py.contract import qos
from clover_sim.firmware import SLOW_HZ
from clover_sim.imu_synth import FUSION_RATE
from clover_sim.testing import SimProcess

from ..ros_harness import RosClient, diag_values, ros_domain, start_driver, wait_until
from .helpers import diag_after

pytestmark = pytest.mark.process

# frames sent per rate (docs/testing.md: the detection power this keeps): at 1e-3 about 26 % of
# them are damaged (~940), at 1e-2 about 95 % (~3400). The robot sends IMU at the fusion-mode
# BNO055's 100 Hz plus IMU_AUX and STATUS at SLOW_HZ each: 120 frames/s, so 30 s per rate.
FRAMES = 3600
FRAMES_PER_S = FUSION_RATE + 2 * SLOW_HZ
# the link process may be this far behind on its reads when the pty hangs up, and those frames
# are lost with it: test_stress's heartbeat bound (150 ms, half the robot's 300 ms watchdog)
# holds the same process to that latency beside two CPU hogs
READ_LAG_S = 0.150
# the driver starts first and tries the port every REOPEN_S: what the sim sends before the driver
# opens it (pyserial flushes the kernel's input queue at open) is at most that long (the driver's
# own start took 8 s at load 7: 1000 frames, 65 of them intact at 1e-2, were counted as lost)
REOPEN_S = 0.1


def raw_fields(m) -> tuple:
    """The published sample back in the robot's raw units (ax, ay, az, gx, gy, gz)."""
    return (round(m.linear_acceleration.x * 100), round(m.linear_acceleration.y * 100),
            round(m.linear_acceleration.z * 100), round(m.angular_velocity.x * 900),
            round(m.angular_velocity.y * 900), round(m.angular_velocity.z * 900))


@pytest.mark.parametrize('rate, seed', [(1e-3, 91), (1e-2, 92)])
def test_damage_never_reaches_the_topics_and_is_counted(rate, seed, tmp_path):
    domain = ros_domain()
    link = str(tmp_path / 'clover-pty')
    with start_driver(link, domain, f'reconnect_min:={REOPEN_S / 2}', f'reconnect_max:={REOPEN_S}') as drv, \
            SimProcess('--seed', str(seed), '--flip-rate', str(rate), '--drop-rate', str(rate),
                       '--tx-log', link=link) as sim, RosClient(domain) as ros:
        raw = ros.collect(Imu, 'imu/data_raw', qos.SENSOR_SUB_LOSSLESS)
        diags = ros.collect(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        wait_until(lambda: raw, 30, 'first IMU sample: ' + drv.output()[-600:])
        def sent() -> int:
            return sim.truth().get('injected', {}).get('tx', {}).get('frames', 0)

        start = sent()             # then FRAMES frames (IMU 100/s is 5/6 of them)
        wait_until(lambda: sent() >= start + FRAMES, 3 * FRAMES / FRAMES_PER_S, f'{FRAMES} frames sent',
                   step=0.2)
        t_stop = time.time_ns()
        sim.stop()
        # the driver read what the sim sent before its hang-up, then saw the hang-up: the first
        # diagnostics after it count that loss (and every frame read before it)
        wait_until(lambda: diag_after(diags, t_stop).get('link', 'up') != 'up', 10,
                   f'diagnostics after the hang-up: {diag_values(diags)}')
        truth = sim.truth()
        v = diag_after(diags, t_stop)
        losses_in_run = int(v['link_losses']) - 1      # the hang-up at the end is the last one
        assert drv.alive() and 'Traceback' not in drv.output(), drv.output()[-2000:]
    sent = {tuple(s[1:]) for s in truth['tx_imu']}
    published = [raw_fields(m) for m in raw]
    corrupted = [p for p in published if p not in sent]
    inj = truth['injected']['tx']
    rejected = {k: int(v[k]) for k in ('crc_errors', 'bad_lengths', 'unknown_types', 'cobs_errors')}
    print(f'rate {rate:g}: sim sent {inj["frames"]} frames, damaged {inj["frames_damaged"]}, '
          f'lost {inj["frames_lost"]}, bits flipped {inj["bits_flipped"]}, bytes dropped '
          f'{inj["bytes_dropped"]}; driver frames_ok {v["frames_ok"]}, lost_frames {v["lost_frames"]}, '
          f'rejected {rejected}, resyncs {v["resyncs"]}, reconnects {v["reconnects"]}, '
          f'link_losses {v["link_losses"]} ({losses_in_run} during the run); published {len(published)} of {len(sent)} IMU sent, '
          f'corrupted {len(corrupted)}')
    assert not corrupted, corrupted[:5]
    assert inj['frames_damaged'] > 0.5 * inj['frames'] * (1 - (1 - rate) ** (9 * 33))
    # every frame the sim sent intact was accepted, but those sent before the driver opened the
    # port (REOPEN_S of stream), those in flight at the hang-up (a few in the pty's buffer, plus
    # READ_LAG_S of stream not yet read) and those a reconnect during the run flushed from the
    # port's input buffer (<= 0.5 s of stream)
    in_flight = inj['frames'] - inj['frames_lost'] - int(v['frames_ok'])
    assert 0 <= in_flight <= 5 + math.ceil((REOPEN_S + READ_LAG_S) * FRAMES_PER_S) + 100 * losses_in_run, in_flight
    assert len(published) > 0.5 * int(v['frames_ok'])   # IMU: 5/6 of the frames, ~70 % of the intact at 1e-2
    # every frame the injection made undecodable shows as a sequence gap at the driver, except
    # one among the last frames before the sim closed its pty (no later frame reveals the gap) and,
    # after a link loss during the run (at 1e-2: a handshake that timed out), those lost before
    # the first intact frame of the new connection (the sequence restarts there)
    # ... and those lost after the last intact frame before the hang-up, and before the first
    # intact frame after the driver opened the port (plus REOPEN_S of stream before it): each a
    # run whose length is geometric in the share of intact frames, bounded here at a 1e-4 chance
    # of being longer
    p_intact = (1 - rate) ** (9 * 33)
    tail = math.ceil(math.log(1e-4) / math.log(1 - p_intact))
    slack = 2 + 2 * tail + math.ceil(REOPEN_S * FRAMES_PER_S) + 50 * losses_in_run
    assert inj['frames_lost'] - slack <= int(v['lost_frames']) <= inj['frames_lost']
    # a damaged frame is rejected once, or twice when a flip made a 0x00 inside it (two blocks);
    # a dropped delimiter merges two frames into one rejected block
    assert 0 < sum(rejected.values()) <= 2 * inj['frames_damaged']
    assert int(v['resyncs']) >= sum(rejected.values())      # + overflows (a dropped delimiter)
    assert not math.isnan(float(v['imu_rate_hz']))
