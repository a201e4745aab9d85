"""`clover sim` as a subprocess driven by a minimal protocol client over the pty (no ROS)."""
import os
import subprocess
import sys
import time

import pytest

from clover_msgs_py.protocol import (ArmCmd, DisarmCmd, Event, EventKind, Fault, ImuAccel, ImuSample,
                                     ReelWind, Result, RobotState, Status, StreamConfig, TimeEcho)
from clover_sim import jump_profile
from clover_sim.testing import ProtocolClient, SimProcess

pytestmark = pytest.mark.process

NO_WATCHDOG = ('--watchdog-ms', '600000')


def events(client, kind=None):
    seen = {}
    for m in client.messages(Event):
        seen.setdefault(m.event_id, m)
    return [m for m in seen.values() if kind is None or m.kind == kind]


def jump(client, timeout=10.0):
    assert client.command(lambda i: ArmCmd(cmd_id=i)).result == Result.OK
    assert client.command(lambda i: ReelWind(cmd_id=i, speed_permille=1000, max_duration_ms=65535)).result == Result.OK
    client.wait_for(lambda m: isinstance(m, Event) and m.kind == EventKind.LANDING, timeout=timeout)


def test_handshake_jump_truth_matches_model(tmp_path):
    link = str(tmp_path / 'clover0')
    with SimProcess(*NO_WATCHDOG, fast=True, link=link) as sim:
        assert sim.port == link and os.path.realpath(link).startswith('/dev/pts/')
        with ProtocolClient(sim.port) as c:
            reply = c.hello()
            assert reply.state == RobotState.IDLE and reply.boot_id != 0
            ack = c.command(lambda i: ReelWind(cmd_id=i, speed_permille=500, max_duration_ms=1000))
            assert ack.result == Result.BAD_STATE
            assert c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=100, fields=7)).result == Result.OK
            jump(c)
            # the capture ends 300 ms after the landing plus the chip's switch (26 ms+): wait for it
            end = c.wait_for(lambda m: isinstance(m, Event) and m.kind == EventKind.CAPTURE_END, timeout=5.0)
            # ... and the fusion stream is back: 100 ms of it at the chip's 100 Hz after the switch
            c.wait_for(lambda m: isinstance(m, ImuSample) and m.t_us > end.t_us + 100_000, timeout=5.0)
            assert len([s for s in c.messages(ImuSample) if s.t_us >= end.t_us]) >= 9
            kinds = [e.kind for e in events(c) if e.kind != EventKind.BOOT]
            assert kinds == [EventKind.CAPTURE_START, EventKind.LATCH_RELEASE, EventKind.TAKEOFF,
                             EventKind.LANDING, EventKind.CAPTURE_END]
            doc = sim.wait_truth(1)
            (truth,) = doc['jumps']
            rel, off, land = (events(c, k)[0] for k in (EventKind.LATCH_RELEASE, EventKind.TAKEOFF, EventKind.LANDING))
            assert (rel.t_us, off.t_us, land.t_us) == (truth['mcu_release_us'], truth['mcu_takeoff_us'], truth['mcu_landing_us'])
            # the IMU saw the jump in the capture mode (16 g): the push above the fusion mode's
            # 4 g and unclipped, ~0 g in flight
            imu = [s for m in c.messages(ImuAccel) for s in m.samples()]
            assert len(imu) > 500
            push = [s for s in imu if truth['mcu_release_us'] < s.t_us < truth['mcu_takeoff_us']]
            assert any(abs(s.az) > 4 * 980.665 and not s.sat for s in push)
            flight = [s.az for s in imu if truth['mcu_takeoff_us'] + 200000 < s.t_us < truth['mcu_landing_us'] - 20000]
            assert flight and max(abs(a) for a in flight) < 150
            status = c.wait_for(lambda m: isinstance(m, Status) and m.t_us > land.t_us)
            assert status.state == RobotState.LANDED and status.rx_frames > 3
            sim.redock()
            c.wait_for(lambda m: isinstance(m, Event) and m.kind == EventKind.REDOCK)
    model = jump_profile.build_profile(jump_profile.load())
    assert truth['flight_time'] == pytest.approx(model.flight_time, rel=1e-9)
    assert truth['v0'] == pytest.approx(model.v0, rel=1e-9)
    assert truth['efficiency'] == pytest.approx(model.efficiency, rel=1e-9)
    assert truth['t_landing'] - truth['t_takeoff'] == pytest.approx(model.flight_time)
    assert truth['t_takeoff'] - truth['t_release'] == pytest.approx(model.push_time)


def test_params_override_changes_truth():
    with SimProcess(*NO_WATCHDOG, '--set', 'mu_c=0.02', fast=True) as sim:
        with ProtocolClient(sim.port) as c:
            c.hello()
            jump(c)
        doc = sim.wait_truth(1)
    model = jump_profile.build_profile(jump_profile.load(overrides={'mu_c': 0.02}))
    assert doc['jumps'][0]['flight_time'] == pytest.approx(model.flight_time)
    assert doc['jumps'][0]['flight_time'] < 0.59


def test_watchdog_client_silent_while_winding():
    with SimProcess() as sim:                 # real time: the watchdog is about wall-clock silence
        with ProtocolClient(sim.port) as c:
            c.hello()
            assert c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=50, fields=4)).result == Result.OK
            assert c.command(lambda i: ArmCmd(cmd_id=i)).result == Result.OK
            assert c.command(lambda i: ReelWind(cmd_id=i, speed_permille=100, max_duration_ms=60000)).result == Result.OK
            echo = c.wait_for(lambda m: isinstance(m, TimeEcho))
            last = c.wait_for(lambda m: isinstance(m, TimeEcho) and m.pc_time_ns > echo.pc_time_ns)
            # silence from now on (the last frame we sent is the heartbeat `last` echoes)
            ev = c.wait_for(lambda m: isinstance(m, Event) and m.kind == EventKind.WATCHDOG,
                            timeout=2.0, heartbeat=False)
            assert 295 <= ev.value <= 320
            assert 0.295e6 <= ev.t_us - last.mcu_rx_us <= 0.320e6
            st = c.wait_for(lambda m: isinstance(m, Status) and m.t_us > ev.t_us)
            assert st.reel == 0 and st.state == RobotState.FAULT and st.faults == Fault.WATCHDOG
            assert c.command(lambda i: ArmCmd(cmd_id=i)).result == Result.FAULT
            assert c.command(lambda i: DisarmCmd(cmd_id=i)).result == Result.OK
            assert c.command(lambda i: ArmCmd(cmd_id=i)).result == Result.OK
    assert sim.truth()['jumps'] == []


def test_retransmission_acked_not_reexecuted():
    with SimProcess(*NO_WATCHDOG, fast=True) as sim:
        with ProtocolClient(sim.port) as c:
            c.hello()
            assert c.command(lambda i: ArmCmd(cmd_id=i), cmd_id=40).result == Result.OK
            assert c.command(lambda i: ReelWind(cmd_id=i, speed_permille=50, max_duration_ms=65535), cmd_id=41).result == Result.OK
            # the same id again: OK (stored), whereas a new id would be BUSY
            assert c.command(lambda i: ReelWind(cmd_id=i, speed_permille=50, max_duration_ms=65535), cmd_id=41).result == Result.OK
            assert c.command(lambda i: ReelWind(cmd_id=i, speed_permille=50, max_duration_ms=65535), cmd_id=42).result == Result.BUSY


def test_fault_injection_counts_match_receiver():
    args = ('--drop-rate', '2e-3', '--flip-rate', '2e-4', '--seed', '7', *NO_WATCHDOG)
    with SimProcess(*args, fast=True) as sim:
        with ProtocolClient(sim.port) as c:
            c.hello()
            while True:
                try:
                    if c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=100, fields=7), timeout=1).result == Result.OK:
                        break
                except TimeoutError:
                    pass
            t_end = time.monotonic() + 1.5
            while time.monotonic() < t_end:
                c.poll(0.02)
            c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=1, fields=0), timeout=5)
            c.poll(0.3)
            c.serial.write(b'\x00')
        assert sim.stop() == 0
        doc = sim.truth()
        inj = doc['injected']['tx']
    stats = c.deframer.stats
    assert inj['frames'] > 1000 and inj['frames_damaged'] > 10
    assert inj['bits_flipped'] > 0 and inj['bytes_dropped'] > 0
    assert stats.frames_rejected + stats.overflows > 10
    received = stats.frames_ok
    # everything the sim sent either arrived intact or was lost by injection (the tail after the
    # last STREAM-off ACK is only a few frames)
    assert inj['frames'] - inj['frames_lost'] - received <= 3
    assert inj['frames'] - inj['frames_lost'] - received >= 0
    assert doc['injected']['rx']['frames_damaged'] == 0


def test_link_drop_and_reopen_same_path(tmp_path):
    import serial
    link = str(tmp_path / 'clover1')
    with SimProcess(*NO_WATCHDOG, '--link-drop-after', '1.0', '--link-down', '0.3', link=link) as sim:
        first = os.path.realpath(link)
        c = ProtocolClient(sim.port)
        try:
            c.hello()
            with pytest.raises(serial.SerialException):
                t_end = time.monotonic() + 3
                while time.monotonic() < t_end:
                    c.poll(0.05)
        finally:
            c.close()
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and (not os.path.exists(link) or os.path.realpath(link) == first):
            time.sleep(0.05)
        with ProtocolClient(sim.port) as c2:
            assert c2.hello().state == RobotState.IDLE
        assert sim.stop() == 0
        assert sim.truth()['injected']['link_drops'] == 1


def test_a_drop_leaves_no_symlink_to_a_pty_number_another_may_take(tmp_path):
    """During a drop the link path is gone (a client's reopen fails), not left to the closed
    /dev/pts/N, which the kernel gives to the next pty opened (here: another's, at once)."""
    from clover_sim.transport import PtyTransport
    link = tmp_path / 'clover-pty'
    t = PtyTransport(str(link))
    try:
        assert os.readlink(link) == t.device
        t.drop()
        other = os.openpty()                     # another robot's pty: may get our old number
        try:
            assert not os.path.lexists(link), f'{link} -> {os.readlink(link)} during the drop (other: {os.ttyname(other[1])})'
            t.reopen()
            assert os.readlink(link) == t.device and os.ttyname(other[1]) != t.device
        finally:
            for fd in other:
                os.close(fd)
    finally:
        t.close()


def test_reboot_gives_new_boot_id():
    with SimProcess(*NO_WATCHDOG, '--reboot-after', '0.5') as sim:
        with ProtocolClient(sim.port) as c:
            first = c.hello().boot_id
            time.sleep(0.7)
            second = c.hello().boot_id
    assert first != second
    assert sim.truth()['injected']['boot_ids'] == [first, second]


def test_socket_transport():
    with SimProcess('--socket', '0', *NO_WATCHDOG, fast=True) as sim:
        assert sim.port.startswith('socket://127.0.0.1:')
        with ProtocolClient(sim.port) as c:
            assert c.hello().state == RobotState.IDLE
            jump(c)


@pytest.mark.parametrize('args,reason', [
    (['--imu-rate', '0'], "'imu_rate' = 0 is out of range 1..1000"),
    (['--accel-range-g', '3'], "'accel_range_g' = 3.0 is not one of 2, 4, 8, 16"), (['--set', 'nope=1'], 'nope'),
    (['--drop-rate', '2'], "'drop_rate' = 2.0 is out of range 0..1"), (['--params', '/nonexistent.yaml'], ''),
    (['--link', '/tmp/x', '--socket', '0'], 'link and socket exclude each other'),
    # the old names are refused with the new one, never mapped (docs/architecture.md, Vocabulary)
    (['--rate', '150'], '--rate was renamed: use --imu-rate'),
    (['--noise', '0.1'], '--noise was renamed: use --accel-noise'),
    (['--accel-range', '4'], '--accel-range was renamed: use --accel-range-g')])
def test_bad_input_exit_2(args, reason):
    p = subprocess.run([sys.executable, '-m', 'clover_bringup.cli', 'sim', *args],
                       capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL)
    assert p.returncode == 2
    assert p.stdout == '' and len(p.stderr.strip().splitlines()) == 1
    assert reason in p.stderr
