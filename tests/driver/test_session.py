"""The sans-I/O LinkSession against the virtual robot's Firmware object, on simulated time.

No threads, no port, no ROS: bytes go from the session to Firmware.feed and back through
encode(), both clocks advance by `dt` per step, so each test is exact and fast.
"""
import pytest

from clover_driver.config import DriverConfig
from clover_driver.session import CommandDone, ImuOut, LinkOut, LinkSession, LinkState
from clover_msgs_py.protocol import ArmCmd, ReelWind, Result, encode
from clover_sim import jump_profile
from clover_sim.firmware import Firmware, FirmwareConfig, framing_of

EPOCH_NS = 1_700_000_000 * 10**9


@pytest.fixture(scope='module')
def profile():
    return jump_profile.build_profile(jump_profile.load())


class Bench:
    """A session wired to a firmware; `run(t_end)` steps both; `cut` drops robot -> PC bytes."""

    def __init__(self, profile, **cfg):
        self.fw = Firmware(FirmwareConfig(), profile)
        self.s = LinkSession(DriverConfig(port='sim', **cfg))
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
    assert 2.9 * 150 <= len(imu) <= 3.0 * 150       # streaming from the handshake on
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
    b.cut = True
    b.run(1.6)
    assert states(b.events)[-1] is LinkState.DISCONNECTED
    assert 'no valid frame' in b.s.stats.last_loss_reason
    assert b.s.stats.losses == 1
    # the caller reopens at reopen_at; the robot answers again
    b.cut = False
    b.run(b.s.reopen_at)
    b.s.port_opened(b.t)
    b.run(b.t + 0.5)
    assert b.s.state is LinkState.UP and b.s.stats.reconnects == 1


def test_command_while_not_up_fails_at_once(profile):
    s = LinkSession(DriverConfig(port='sim'))
    p = s.submit(lambda cid: ArmCmd(cid), 1.0, 0.0)
    assert p.done and p.error is not None and s.take_output() == b''
