"""Fault campaign, link drops: 20 drops in a row while streaming and while winding.

The virtual robot closes its pty (20 times) and reopens it at the same symlink after LINK_DOWN s.
The test drops the link itself (the sim's `link-drop` command) once the stack is in the state the
drop is meant to hit: streaming again for STREAMING_S after the previous drop, or winding. (With
drops on the sim's own timer, every 2.5 s from its start, a driver that started late under load
missed the first drop, and a drop could come before the test had the robot winding again: each
test had to be at a given step within a fixed time of the sim's start.) Measured per drop: the
reconnect time, from the instant the sim reopened the link to the first IMU sample the test
receives again (the driver cannot do better than the link being back), and the outage, from the
drop to that sample.
"""
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from clover_msgs_py.contract import qos
from clover_sim.imu_synth import FUSION_RATE
from clover_sim.testing import SimProcess

from ..ros_harness import RosClient, diag_values, ros_domain, start_driver, wait_until
from .helpers import link_back_times, link_drop_times, summary

pytestmark = pytest.mark.process

DROPS = 20
LINK_DOWN = 0.5
STREAMING_S = 1.5        # of stream received between a reconnect and the next drop


def sim_args(seed: int) -> list[str]:
    return ['--seed', str(seed), '--link-down', str(LINK_DOWN)]


def link_drops(sim) -> int:
    return sim.truth().get('injected', {}).get('link_drops', 0)


def drop_link(sim, before: int) -> None:
    """Drop the link now (the sim's `link-drop`): its `before + 1`-th drop, in its truth file."""
    sim.command('link-drop')
    wait_until(lambda: link_drops(sim) > before, 5, f'link drop {before + 1}')


def reconnect_times(sim, rx_ns: list[int]) -> tuple[list[float], list[float]]:
    """Per drop: (link back -> first sample received after it, drop -> that sample), in s."""
    epoch = sim.truth()['epoch_time_ns']
    err = sim.stderr()
    backs, drops = link_back_times(err), link_drop_times(err)
    assert len(backs) == len(drops) == DROPS, err[-2000:]
    rx = np.array(rx_ns, dtype=np.int64)
    reconnect, outage = [], []
    for t_drop, t_back in zip(drops, backs):
        back_ns = epoch + int(t_back * 1e9)
        after = rx[rx > back_ns]
        assert after.size, f'no sample after the link came back at t={t_back}'
        reconnect.append((after[0] - back_ns) / 1e9)
        outage.append((after[0] - (epoch + int(t_drop * 1e9))) / 1e9)
    return reconnect, outage


def test_twenty_link_drops_while_streaming(tmp_path, record_property):
    domain = ros_domain()
    link = str(tmp_path / 'clover-pty')
    rx_ns: list[int] = []
    with SimProcess(*sim_args(81), link=link) as sim, start_driver(link, domain) as drv, \
            RosClient(domain) as ros:
        raw = ros.collect(Imu, 'imu/data_raw', qos.SENSOR_SUB_LOSSLESS,
                          callback=lambda m: rx_ns.append(time.time_ns()))
        diags = ros.collect(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        wait_until(lambda: raw, 20, 'first IMU sample: ' + drv.output()[-400:])
        for i in range(DROPS):
            # streaming: STREAMING_S of samples since the first one / since the previous drop (a
            # sample in flight at a drop may still come, but no second's worth until the reconnect)
            n = len(raw)
            wait_until(lambda: len(raw) >= n + STREAMING_S * FUSION_RATE, 10 + STREAMING_S,
                       f'streaming again after drop {i}: {diag_values(diags)}')
            drop_link(sim, i)
        wait_until(lambda: diag_values(diags).get('reconnects') == str(DROPS), 10,
                   f'reconnects = {DROPS}: {diag_values(diags)}')
        n = len(raw)
        wait_until(lambda: len(raw) > n + STREAMING_S * FUSION_RATE, 5, 'publishing after the last drop')
        v = diag_values(diags)
        assert drv.alive() and sim.proc.poll() is None, drv.output()[-2000:]
        assert 'Traceback' not in drv.output()
        assert int(v['reconnects']) == sim.truth()['injected']['link_drops'] == DROPS
        assert int(v['link_losses']) == DROPS
        assert v['link'] == 'up', v
        # the node's top status OK again (it takes the worst task level): the imu task's window
        # that held the last outage was slow (WARN); the next whole one (1 s at diagnostics_rate
        # 1 Hz) is at the rate: 2 windows, 5 s allowed on a loaded machine
        wait_until(lambda: diag_values(diags).get('_level') == 0, 5, f'the driver OK again: {diag_values(diags)}')
        reconnect, outage = reconnect_times(sim, rx_ns)
    print(f'streaming: reconnect after link back {summary(reconnect)}; outage {summary(outage)}')
    record_property('reconnect_s', [float(x) for x in reconnect])   # plain floats: sent between xdist processes
    assert max(reconnect) < 2.0, reconnect
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in raw])
    assert (np.diff(stamps) > 0.2).sum() == DROPS        # one gap per drop, none elsewhere
    assert np.all(np.diff(stamps) > 0)


def test_twenty_link_drops_while_winding(tmp_path):
    """Wound at 0.3 % speed (no release in the test's time) before every drop: after each
    reconnect the robot reports the reel stopped and WATCHDOG latched; disarm + arm re-arms."""
    domain = ros_domain()
    link = str(tmp_path / 'clover-pty')
    rx_ns: list[int] = []
    # reopen attempts every <= LINK_DOWN s: a first attempt just before the sim's reopen (late at
    # load) then costs one LINK_DOWN, not the default backoff's 1 + 2 + ... s (this test is about
    # the latched fault; the streaming test times the reconnect with the default backoff)
    with SimProcess(*sim_args(82), link=link) as sim, \
            start_driver(link, domain, 'wind_speed:=0.003', 'diagnostics_rate:=10.0',
                         f'reconnect_min:={LINK_DOWN}', f'reconnect_max:={LINK_DOWN}') as drv, \
            RosClient(domain) as ros:
        ros.collect(Imu, 'imu/data_raw', qos.SENSOR_SUB_LOSSLESS,
                    callback=lambda m: rx_ns.append(time.time_ns()))
        diags = ros.collect(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        wait_until(lambda: ros.call(Trigger, 'ping').success, 20, 'ping: ' + drv.output()[-400:])

        def drops() -> int:
            return link_drops(sim)

        def fresh_diag(reconnects: int) -> dict:
            """The first diagnostics after that reconnect with a robot STATUS in it: the driver
            forgets the STATUS at a loss, so the reel state there was heard over the new link."""
            for a in list(diags):
                v = diag_values([a])
                if v.get('reconnects') == str(reconnects) and v.get('link') == 'up' and 'reel' in v:
                    return v
            return {}

        for i in range(DROPS):
            assert drops() == i, f'drop {i + 1} came before the robot was winding again'
            if i:
                try:
                    wait_until(lambda: fresh_diag(i), 5, f'link up after drop {i}')
                except AssertionError as exc:     # the state at the timeout, not at the call
                    raise AssertionError(f'{exc}: newest {diag_values(diags)}\nsim: {sim.stderr()[-1500:]}') from None
                v = fresh_diag(i)
                assert v['reel'] == 'stopped' and 'watchdog' in v['faults'] and v['robot_state'] == 'fault', v
                r = ros.call(Trigger, 'wind')
                assert not r.success and 'faulted' in r.message, r.message
                assert ros.call(Trigger, 'disarm').success
            r = ros.call(Trigger, 'arm')
            assert r.success, r.message
            r = ros.call(Trigger, 'wind')
            assert r.success, r.message
            wait_until(lambda: diag_values(diags).get('reel') == 'winding', 2, 'reel winding')
            drop_link(sim, i)                          # while winding: a fact, not a timer
        wait_until(lambda: fresh_diag(DROPS), 5, f'link up after drop {DROPS}')
        v = fresh_diag(DROPS)
        assert v['reel'] == 'stopped' and 'watchdog' in v['faults'] and v['robot_state'] == 'fault', v
        assert int(v['reconnects']) == sim.truth()['injected']['link_drops'] == DROPS
        assert drv.alive() and sim.proc.poll() is None and 'Traceback' not in drv.output()
        assert not sim.truth()['jumps']                # never wound up to the release
        reconnect, outage = reconnect_times(sim, rx_ns)
    print(f'winding: reconnect after link back {summary(reconnect)}; outage {summary(outage)}')
    assert max(reconnect) < 2.0, reconnect
