"""The sans-I/O LinkProtocol against the virtual robot's Firmware object, on simulated time.

No threads, no port, no ROS: bytes go from the session to Firmware.feed and back through
encode(), both clocks advance by `dt` per step, so each test is exact and fast.
"""
import numpy as np
import pytest

from clover_driver.config import DriverConfig
from clover_driver.session import CommandDone, EventOut, ImuOut, LinkOut, LinkProtocol, LinkState
from clover_msgs_py.protocol import AccelSample, ArmCmd, EventKind, ReelWind, Result, encode
from clover_sim import jump_profile
from clover_sim.firmware import Firmware, FirmwareConfig, framing_of
from clover_sim.imu_synth import McuClock

pytestmark = pytest.mark.fast

EPOCH_NS = 1_700_000_000 * 10**9


@pytest.fixture(scope='module')
def profile():
    return jump_profile.build_profile(jump_profile.load())


class Bench:
    """A session wired to a firmware; `run(t_end)` steps both; `cut` drops robot -> PC bytes."""

    def __init__(self, profile, fw_config=None, **cfg):
        self.fw = Firmware(fw_config or FirmwareConfig(), profile)
        self.s = LinkProtocol(DriverConfig(port='sim', **cfg))
        self.t = 0.0
        self.events = []
        self.cut = False          # robot -> PC silent
        self.drop_next_pc_write = False
        self.s.port_opened(0.0)

    def run(self, t_end, dt=0.001):
        while self.t < t_end:
            self.t += dt
            t = self.t
            self.s.tick(t, EPOCH_NS + int(t * 1e9))
            self._pump(t)

    def _pump(self, t):
        out = self.s.take_output()
        replies = self.fw.step(t)
        if out:
            if self.drop_next_pc_write:
                self.drop_next_pc_write = False
            else:
                replies += self.fw.feed(out, t)
        wire = b''.join(encode(m, self.fw.next_seq(), framing_of(m)) for _, m in sorted(replies, key=lambda r: r[0]))
        if wire and not self.cut:
            self.s.receive(wire, t, EPOCH_NS + int(t * 1e9))
        self.events += self.s.take_events()
        if self.s.close_request:
            self.s.lost(self.s.close_request, t)
            self.events += self.s.take_events()

    def deliver(self, replies, t):
        """Robot -> PC: frames the firmware produced outside step/feed (a reboot)."""
        wire = b''.join(encode(m, self.fw.next_seq(), framing_of(m)) for _, m in sorted(replies, key=lambda r: r[0]))
        self.s.receive(wire, t, EPOCH_NS + int(t * 1e9))
        self.events += self.s.take_events()

    def submit(self, build):
        p = self.s.submit(build, 1.0, self.t)
        self._pump(self.t)
        return p


def states(events):
    return [e.state for e in events if isinstance(e, LinkOut)]


def test_handshake_stream_and_heartbeat_grid(profile):
    b = Bench(profile)
    b.run(3.0)
    assert states(b.events) == [LinkState.HANDSHAKING, LinkState.UP]
    imu = [e for e in b.events if isinstance(e, ImuOut)]
    chip_rate = 100.0 * (1 + b.fw.imu.clock_error)   # the BNO055's own 100 Hz (fusion)
    assert 2.9 * chip_rate <= len(imu) <= 3.0 * chip_rate + 1       # streaming from the handshake on
    gaps = b.fw.heartbeat_gaps
    assert len(gaps) >= 25
    assert max(gaps) <= 0.1 + 0.0011 and min(gaps) >= 0.1 - 0.0011   # 10 Hz, to one step
    assert b.fw.state.name == 'IDLE' and not b.fw.faults


def test_command_retransmitted_with_same_id_runs_once(profile):
    b = Bench(profile)
    b.run(0.5)
    b.drop_next_pc_write = True      # the first ARM frame is lost on the way
    p = b.s.submit(lambda cid: ArmCmd(cid), 1.0, b.t)
    b._pump(b.t)
    b.run(b.t + 0.4)
    assert p.done and p.result is Result.OK
    assert b.s.stats.retransmissions >= 1
    done = [e for e in b.events if isinstance(e, CommandDone) and e.pending is p]
    assert len(done) == 1
    # a second, new command runs under a new id
    p2 = b.submit(lambda cid: ReelWind(cid, 100, 200))
    b.run(b.t + 0.2)
    assert p2.result is Result.OK and p2.msg.cmd_id != p.msg.cmd_id


def test_silence_is_a_loss_and_the_session_reconnects(profile):
    b = Bench(profile)
    b.run(1.0)
    assert b.s.last_status is not None
    b.cut = True
    b.run(1.6)
    assert states(b.events)[-1] is LinkState.DISCONNECTED
    assert 'no valid frame' in b.s.stats.last_loss_reason
    assert b.s.stats.losses == 1
    assert b.s.last_status is None          # what the robot said before the loss is not reported as now
    # the caller reopens at reopen_at; the robot answers again
    b.cut = False
    b.run(b.s.reopen_at)
    b.s.port_opened(b.t)
    b.run(b.t + 0.5)
    assert b.s.state is LinkState.UP and b.s.stats.reconnects == 1


def test_command_while_not_up_fails_at_once(profile):
    s = LinkProtocol(DriverConfig(port='sim'))
    p = s.submit(lambda cid: ArmCmd(cid), 1.0, 0.0)
    assert p.done and p.error is not None and s.take_output() == b''


def test_events_once_each_and_stamped_at_the_true_instant(profile):
    # an MCU clock that wraps (uint32 us) 2 s after boot and runs 80 ppm fast
    clock = McuClock(offset_s=2 ** 32 * 1e-6 - 2.0, drift_ppm=80.0)
    b = Bench(profile, FirmwareConfig(clock=clock))
    b.run(1.0)
    b.submit(lambda cid: ArmCmd(cid))
    b.submit(lambda cid: ReelWind(cid, 1000, 65535))
    while not b.fw.truths and b.t < 60.0:
        b.run(b.t + 0.5)
    truth = b.fw.truths[0]
    b.run(truth.t_landing + 0.5)
    events = [e for e in b.events if isinstance(e, EventOut)]
    ids = [e.event.event_id for e in events]
    assert len(ids) == len(set(ids))                              # each event delivered once ...
    assert b.s.stats.duplicate_events == 2 * len(ids)             # ... of the three copies sent
    by_kind = {EventKind(e.event.kind): e.stamp_ns for e in events}
    for kind, t_true in ((EventKind.LATCH_RELEASE, truth.t_release), (EventKind.TAKEOFF, truth.t_takeoff),
                         (EventKind.LANDING, truth.t_landing)):
        # PC clock = EPOCH + true time here; the bench delivers within one 1 ms step
        assert abs(by_kind[kind] - (EPOCH_NS + t_true * 1e9)) < 2e6, kind
    imu = [e for e in b.events if isinstance(e, ImuOut)]
    raw = [e.sample.t_us for e in imu]
    assert any(y < x for x, y in zip(raw, raw[1:]))                 # the MCU counter wrapped ...
    stamps = [e.stamp_ns for e in imu]
    assert all(y > x for x, y in zip(stamps, stamps[1:]))           # ... the stamps did not


def test_reboot_under_a_live_link_rehandshakes_and_restamps(profile):
    b = Bench(profile)
    b.run(1.5)
    first_boot = b.s.robot.boot_id
    before = len(b.events)
    b.deliver(b.fw.reboot(b.t), b.t)
    b.run(b.t + 1.5)
    after = b.events[before:]
    assert states(after)[:1] == [LinkState.HANDSHAKING] and b.s.state is LinkState.UP
    assert b.s.stats.reboots == 1 and b.s.robot.boot_id == b.fw.boot_id != first_boot
    # the MCU clock restarted at 0: stamps after the new handshake are again the true time
    late = [e for e in after if isinstance(e, ImuOut)][-50:]
    assert len(late) == 50
    assert all(abs(e.stamp_ns - EPOCH_NS - b.fw.t_boot * 1e9 - e.sample.t_us * 1e3) < 2e6 for e in late)


def test_jump_capture_samples_split_stamped_and_the_mode_tracked(profile):
    """IMU_ACCEL frames become one AccelSample each (two per frame), stamped in order with the
    fusion samples around them; CAPTURE_START / CAPTURE_END set the stats' imu_mode and range."""
    b = Bench(profile)
    b.run(0.5)
    assert b.s.stats.imu_mode == 'fusion' and b.s.stats.imu_range_g == 4
    b.submit(lambda cid: ArmCmd(cid))
    b.run(b.t + 0.3)
    assert (b.s.stats.imu_mode, b.s.stats.imu_range_g, b.s.stats.imu_mode_switches) == ('capture', 16, 1)
    b.submit(lambda cid: ReelWind(cid, 1000, 65535))
    while not b.fw.truths and b.t < 60.0:
        b.run(b.t + 0.5)
    b.run(b.fw.truths[0].t_landing + 0.6)
    assert (b.s.stats.imu_mode, b.s.stats.imu_range_g, b.s.stats.imu_mode_switches) == ('fusion', 4, 2)
    imu = [e for e in b.events if isinstance(e, ImuOut)]
    capture = [e for e in imu if isinstance(e.sample, AccelSample)]
    assert b.s.stats.capture_samples == len(capture) > 1000
    stamps = [e.stamp_ns for e in imu]
    assert all(y > x for x, y in zip(stamps, stamps[1:]))
    d = np.diff([e.stamp_ns for e in capture])
    assert np.median(d) == pytest.approx(2e6, rel=0.02)              # 500 Hz
    kinds = [EventKind(e.event.kind) for e in b.events if isinstance(e, EventOut) and e.event.kind != EventKind.BOOT]
    assert kinds[0] == EventKind.CAPTURE_START and kinds[-1] == EventKind.CAPTURE_END
    start = next(e for e in b.events if isinstance(e, EventOut) and e.event.kind == EventKind.CAPTURE_START)
    assert start.stamp_ns == capture[0].stamp_ns                     # at the first capture sample
