"""The link protocol as a sans-I/O session: bytes and time in, bytes and events out.

`LinkProtocol` owns every rule of docs/protocol.md on the PC side (handshake with the
cross-version probe, heartbeat, command ids and retransmission, silence detection, reboot and
event de-duplication, clock sync) and none of the I/O: the caller feeds what the port read with
`receive(data, now, t_rx_ns)`, calls `tick(now, wall_ns)` at `next_deadline()` at the latest,
writes `take_output()` to the port and hands `take_events()` to whoever publishes. `now` is a
monotonic time in seconds, `wall_ns` / `t_rx_ns` the PC clock (ROS time) in ns, so tests drive
it with simulated time against the virtual robot's Firmware object (pattern of h11 and pyserial's
Protocol). Not thread-safe: one owner (RobotLink's I/O thread) or a lock.
"""
from __future__ import annotations

import enum
import random
from dataclasses import dataclass, field

from clover_msgs_py.protocol import (FRAMING_V1, FRAMING_V2, PROTOCOL_VERSION, AccelSample, Ack, Deframer,
                                     Event, EventKind, Frame, Heartbeat, Hello, HelloReply, ImuAccel, ImuAux,
                                     ImuSample, Message, ReelStop, Result, SatFlag, Status,
                                     StreamConfig, StreamField, TimeEcho, encode)

from .clock import ClockSync
from .config import DriverConfig
from .errors import CommandTimeout, LinkDown

SAT_ACCEL = SatFlag.ACCEL_X | SatFlag.ACCEL_Y | SatFlag.ACCEL_Z
HELLO_RETRY = 0.2            # s between HELLOs while handshaking
SEEN_EVENTS = 512            # (boot id, event id) pairs remembered for de-duplication


class LinkState(enum.Enum):
    """Where the link is: only UP carries commands."""
    DISCONNECTED = 'disconnected'
    HANDSHAKING = 'handshaking'
    UP = 'up'
    VERSION_MISMATCH = 'version_mismatch'   # connected, but the firmware speaks another version
    STOPPED = 'stopped'


@dataclass
class LinkStats:
    """Counters the driver reports in /diagnostics (the Deframer's are in `deframer`)."""
    connects: int = 0
    reconnects: int = 0          # successful handshakes after a loss
    losses: int = 0
    reboots: int = 0             # boot id changed
    imu_frames: int = 0
    capture_samples: int = 0     # jump-capture samples (IMU_ACCEL frames carry two each)
    unstamped_imu: int = 0       # IMU frames (or capture samples) before any clock estimate (not published)
    imu_mode: str = 'fusion'     # the BNO055's mode as the robot's CAPTURE_START / CAPTURE_END events say
    imu_range_g: int = 4         # its accelerometer range in force (the events' value), g
    imu_mode_switches: int = 0   # CAPTURE_START and CAPTURE_END events heard
    accel_saturated: int = 0
    events: int = 0
    duplicate_events: int = 0
    commands: int = 0
    retransmissions: int = 0
    command_timeouts: int = 0
    handler_errors: int = 0      # exceptions raised while handling a frame (logged)
    heartbeat_gap_max: float = 0.0   # s, longest interval between two HEARTBEATs sent on one connection
    late_heartbeats: int = 0     # intervals > 1.5 / heartbeat_rate
    last_loss_reason: str = ''


class Due(enum.Enum):
    """What a Resend says is due now."""
    SEND = 'send'
    EXPIRED = 'expired'


@dataclass
class Resend:
    """Send, then resend every `interval` until answered or `deadline` passes: the one retry rule
    of the handshake's HELLO and of each command's retransmission."""
    deadline: float
    next_send: float
    interval: float

    def due(self, now: float) -> Due | None:
        """EXPIRED at or after the deadline; SEND when a (re)send is due (the next one is then
        scheduled `interval` from now); None when nothing is due."""
        if now >= self.deadline:
            return Due.EXPIRED
        if now >= self.next_send:
            self.next_send = now + self.interval
            return Due.SEND
        return None

    def next_due(self) -> float:
        """When due() has something to say next."""
        return min(self.deadline, self.next_send)


# ---- what the session hands out ------------------------------------------------------------

@dataclass
class Pending:
    """A command in flight: sent until its ACK or its deadline; `result` or `error` at the end."""
    msg: Message
    resend: Resend
    result: Result | None = None
    error: Exception | None = None
    done: bool = False
    token: object = None         # the caller's (RobotLink.command: a threading.Event; the link process: its Call's token)


@dataclass(frozen=True)
class ImuOut:
    sample: ImuSample | AccelSample       # AccelSample: a jump-capture sample (no gyro, no orientation)
    stamp_ns: int


@dataclass(frozen=True)
class AuxOut:
    aux: ImuAux
    stamp_ns: int


@dataclass(frozen=True)
class StatusOut:
    status: Status


@dataclass(frozen=True)
class EventOut:
    event: Event
    stamp_ns: int


@dataclass(frozen=True)
class LinkOut:
    state: LinkState
    reason: str


@dataclass(frozen=True)
class HelloOut:
    """A HELLO_REPLY arrived (ping waiters)."""
    reply: HelloReply


@dataclass(frozen=True)
class CommandDone:
    pending: Pending


@dataclass
class _Outbox:
    data: bytearray = field(default_factory=bytearray)
    events: list = field(default_factory=list)


class LinkProtocol:
    """The PC end of the link, pure: see the module docstring for the calling contract."""

    def __init__(self, config: DriverConfig, rng: random.Random | None = None) -> None:
        self.config = config
        self._rng = rng or random.Random()
        self.clock = ClockSync(asymmetry_ns=config.clock_asymmetry * 1e9,
                               follow_pc=config.stamp_clock == 'pc')
        self.deframer = Deframer()
        self.stats = LinkStats()
        self.state = LinkState.DISCONNECTED
        self.robot: HelloReply | None = None
        self.last_status: Status | None = None
        self.connected = False               # the caller has an open port
        self.close_request: str | None = None   # the session wants the port closed (reason)
        self.reopen_at = 0.0
        self._out = _Outbox()
        self._pending: dict[tuple[int, int], Pending] = {}
        self._next_id = self._rng.randrange(1, 0xFFFF)
        self._seq = 0
        self._seen_events: dict[tuple[int, int], None] = {}
        self._nonce = 0
        self._last_rx = 0.0
        self._handshake = Resend(deadline=0.0, next_send=0.0, interval=HELLO_RETRY)
        self._hellos_sent = 0
        self._next_heartbeat = 0.0
        self._last_heartbeat: float | None = None
        self._backoff = config.reconnect_min
        self._lost_since_up = False
        self._ups = 0

    # ---- outputs ------------------------------------------------------------------------

    def take_output(self) -> bytes:
        """Bytes to write to the port now (and forget)."""
        data, self._out.data = bytes(self._out.data), bytearray()
        return data

    def take_events(self) -> list:
        """Events since the last call, in order (ImuOut, LinkOut, CommandDone, ...)."""
        events, self._out.events = self._out.events, []
        return events

    def next_deadline(self) -> float:
        """The latest `now` at which tick() must be called next."""
        if not self.connected:
            return self.reopen_at
        if self.state is LinkState.HANDSHAKING:
            return self._handshake.next_due()
        if self.state not in (LinkState.UP, LinkState.VERSION_MISMATCH):
            return float('inf')
        t = min(self._next_heartbeat, self._last_rx + self.config.link_timeout)
        for p in self._pending.values():
            t = min(t, p.resend.next_due())
        return t

    # ---- port lifecycle (the caller reports) ---------------------------------------------

    def port_opened(self, now: float) -> None:
        """The caller opened the port: start a handshake."""
        self.connected = True
        self.close_request = None
        self.stats.connects += 1
        self.deframer.reset()
        self._last_rx = now
        self._nonce = self._rng.getrandbits(32)
        self._start_handshake(now)
        self._set_state(LinkState.HANDSHAKING, f'opened {self.config.port}')
        self._out.data += b'\x00'     # flush a partial frame the robot may hold from before

    def open_failed(self, reason: str, now: float) -> None:
        """The caller could not open the port: retry after the backoff."""
        self._schedule_reopen(reason, now)

    def lost(self, reason: str, now: float) -> None:
        """The port failed (read/write error) or the session asked to close it: the link is lost."""
        self._lost_since_up = self._ups > 0
        self.stats.losses += 1
        self.stats.last_loss_reason = reason
        self.connected = False
        self.last_status = None   # the robot's state over a link that is gone is not its state now
        self.close_request = None
        self._out.data.clear()
        self._fail_pending(LinkDown(f'link lost: {reason}'))
        self._schedule_reopen(reason, now)

    def stopped(self, reason: str = 'driver stopped') -> None:
        self.connected = False
        self._fail_pending(LinkDown(reason))
        self._set_state(LinkState.STOPPED, reason)

    # ---- input --------------------------------------------------------------------------

    def receive(self, data: bytes, now: float, t_rx_ns: int) -> None:
        """Bytes the port read at `now` (PC clock `t_rx_ns`)."""
        if not data:
            return
        self._last_rx = now
        for frame in self.deframer.feed(data):
            self._handle(frame, now, t_rx_ns)

    def tick(self, now: float, wall_ns: int) -> None:
        """Timing duties due at `now`: handshake retries, heartbeat, retransmissions, silence."""
        if not self.connected or self.close_request:
            return
        cfg = self.config
        if self.state is LinkState.HANDSHAKING:
            due = self._handshake.due(now)
            if due is Due.EXPIRED:
                self._request_close('no HELLO_REPLY (handshake timeout)')
                return
            if due is Due.SEND:
                if self._hellos_sent:
                    # no answer yet: perhaps a protocol-1 robot, deaf to v2 frames; a v1-framed
                    # HELLO gets its HELLO_REPLY (with its version), so the refusal is clear. It
                    # goes first: a v2 robot takes the v2 HELLO after it as the one that counts.
                    self._send(Hello(PROTOCOL_VERSION, self._nonce), FRAMING_V1)
                self._send(Hello(PROTOCOL_VERSION, self._nonce))
                self._hellos_sent += 1
            return
        if self.state not in (LinkState.UP, LinkState.VERSION_MISMATCH):
            return
        if now - self._last_rx > cfg.link_timeout:
            self._request_close(f'no valid frame for {cfg.link_timeout:.2f} s')
            return
        if now >= self._next_heartbeat:
            self._send(Heartbeat(wall_ns))
            if self._last_heartbeat is not None:
                gap = now - self._last_heartbeat
                self.stats.heartbeat_gap_max = max(self.stats.heartbeat_gap_max, gap)
                if gap > 1.5 / cfg.heartbeat_rate:
                    self.stats.late_heartbeats += 1
            self._last_heartbeat = now
            # on the 1/rate grid, unless late by more than a period (then from now)
            nxt = self._next_heartbeat + 1.0 / cfg.heartbeat_rate
            self._next_heartbeat = nxt if nxt > now else now + 1.0 / cfg.heartbeat_rate
        expired = []
        for key, p in self._pending.items():
            due = p.resend.due(now)
            if due is Due.EXPIRED:
                expired.append(key)
            elif due is Due.SEND:
                self.stats.retransmissions += 1
                self._send(p.msg)
        for key in expired:
            p = self._pending.pop(key)
            self.stats.command_timeouts += 1
            self._finish(p, error=CommandTimeout(f'{type(p.msg).__name__}: no ACK in time'))

    # ---- commands -----------------------------------------------------------------------

    def submit(self, build, timeout: float, now: float, token: object = None) -> Pending:
        """Send the command `build(cmd_id)` now and keep resending it until ACK or `timeout`."""
        cmd_id = self._next_id
        self._next_id = self._next_id % 0xFFFF + 1
        msg = build(cmd_id)
        p = Pending(msg, Resend(deadline=now + timeout, next_send=now + self.config.retransmit_interval,
                                interval=self.config.retransmit_interval), token=token)
        self.stats.commands += 1
        if self.state is not LinkState.UP:
            self._finish(p, error=LinkDown(f'link is {self.state.value}'))
            return p
        self._pending[(int(msg.TYPE), cmd_id)] = p
        self._send(msg)
        return p

    def ping(self) -> None:
        """Send a HELLO on the live link (its reply comes as a HelloOut event)."""
        self._send(Hello(PROTOCOL_VERSION, self._nonce))

    # ---- frames -------------------------------------------------------------------------

    def _handle(self, frame: Frame, now: float, t_rx: int) -> None:
        msg = frame.message
        if isinstance(msg, ImuSample):
            self.stats.imu_frames += 1
            self._imu_out(msg, bool(msg.sat & SAT_ACCEL), t_rx)
        elif isinstance(msg, ImuAccel):
            for sample in msg.samples():
                self.stats.capture_samples += 1
                self._imu_out(sample, bool(sample.sat), t_rx)
        elif isinstance(msg, TimeEcho):
            unwrap = self.clock.unwrap
            self.clock.add_exchange(msg.pc_time_ns, unwrap(msg.mcu_rx_us), unwrap(msg.mcu_tx_us), t_rx)
        elif isinstance(msg, Ack):
            self._on_ack(msg, now)
        elif isinstance(msg, ImuAux):
            stamp = self._stamp(msg.t_us, t_rx)
            if stamp is not None:
                self._out.events.append(AuxOut(msg, stamp))
        elif isinstance(msg, Status):
            if self.robot is not None and msg.boot_id != self.robot.boot_id:
                self._on_reboot('STATUS carries a new boot id', now)
                return
            self.last_status = msg
            self._out.events.append(StatusOut(msg))
        elif isinstance(msg, Event):
            self._on_event(msg, t_rx, now)
        elif isinstance(msg, HelloReply):
            self._on_hello_reply(msg, frame.framing, now)

    def _imu_out(self, sample, saturated: bool, t_rx: int) -> None:
        """One IMU sample (fusion or capture) out with its PC stamp, or counted as unstamped."""
        if saturated:
            self.stats.accel_saturated += 1
        stamp = self._stamp(sample.t_us, t_rx)
        if stamp is None:
            self.stats.unstamped_imu += 1
        else:
            self._out.events.append(ImuOut(sample, stamp))

    def _stamp(self, t_us: int, t_rx: int) -> int | None:
        t_mcu = self.clock.unwrap(t_us)
        self.clock.add_arrival(t_mcu, t_rx)
        return self.clock.to_pc_ns(t_mcu)

    def _on_ack(self, ack: Ack, now: float) -> None:
        p = self._pending.pop((ack.cmd_type, ack.cmd_id), None)
        if p is not None:
            self._finish(p, result=Result(ack.result) if ack.result in Result._value2member_map_
                         else Result.UNKNOWN)
        if ack.result == Result.VERSION and self.state is LinkState.UP:
            # the robot took a stray protocol-1 HELLO (our probe) after the v2 one: shake again
            self._fail_pending(LinkDown('robot refused a command with VERSION: re-handshaking'))
            self._start_handshake(now)
            self._set_state(LinkState.HANDSHAKING, 'robot answered VERSION: handshake again')

    def _on_event(self, event: Event, t_rx: int, now: float) -> None:
        if event.kind == EventKind.BOOT and self.state is LinkState.UP:
            # The MCU sends BOOT only after a reset, which also restarts its event ids (so the
            # de-dup below would take the new BOOT for the old one) and its streams (so no STATUS
            # with the new boot id follows) while it still echoes heartbeats. Ask who it is: a
            # new boot id in the HELLO_REPLY re-handshakes (_on_hello_reply).
            self._send(Hello(PROTOCOL_VERSION, self._nonce))
        boot = self.robot.boot_id if self.robot else 0
        key = (boot, event.event_id)
        stamp = self._stamp(event.t_us, t_rx)
        if key in self._seen_events:
            self.stats.duplicate_events += 1
            return
        self._seen_events[key] = None
        if len(self._seen_events) > SEEN_EVENTS:
            self._seen_events.pop(next(iter(self._seen_events)))
        self.stats.events += 1
        if event.kind in (EventKind.CAPTURE_START, EventKind.CAPTURE_END):
            self.stats.imu_mode = 'capture' if event.kind == EventKind.CAPTURE_START else 'fusion'
            self.stats.imu_range_g = event.value
            self.stats.imu_mode_switches += 1
        elif event.kind == EventKind.BOOT:
            self.stats.imu_mode, self.stats.imu_range_g = 'fusion', 4   # the firmware boots into NDOF
        if event.kind == EventKind.LATCH_RELEASE and self.state is LinkState.UP:
            # the firmware stops the reel at release; say so again in case that was missed
            self.submit(lambda cid: ReelStop(cid), self.config.command_timeout, now)
        self._out.events.append(EventOut(event, stamp if stamp is not None else t_rx))

    def _on_hello_reply(self, reply: HelloReply, framing: int, now: float) -> None:
        if framing == FRAMING_V1 and reply.proto_version == PROTOCOL_VERSION:
            return    # a robot of our version answering our v1 probe; its v2 answer counts
        previous = self.robot
        if previous is not None and previous.boot_id != reply.boot_id and self.state is LinkState.UP:
            self._on_reboot('HELLO_REPLY carries a new boot id', now)
            return
        if previous is not None and previous.boot_id != reply.boot_id:
            self.stats.reboots += 1
            self.clock.reset()
            self._seen_events.clear()
        self.robot = reply
        self._out.events.append(HelloOut(reply))
        if self.state is not LinkState.HANDSHAKING:
            return
        if reply.proto_version != PROTOCOL_VERSION:
            self._set_state(LinkState.VERSION_MISMATCH,
                            f'robot speaks protocol {reply.proto_version}, driver {PROTOCOL_VERSION}: '
                            'refusing to command it')
            return
        self._backoff = self.config.reconnect_min
        if self._lost_since_up:
            self.stats.reconnects += 1
        self._lost_since_up = False
        self._ups += 1
        self._next_heartbeat = now
        self._last_heartbeat = None
        self._set_state(LinkState.UP, f'robot firmware {reply.fw_major}.{reply.fw_minor}.{reply.fw_patch}, '
                                      f'boot id {reply.boot_id:08x}')
        self.submit(lambda cid: StreamConfig(cid, self.config.imu_rate, int(StreamField.ALL)),
                    self.config.command_timeout, now)

    def _on_reboot(self, reason: str, now: float) -> None:
        """The MCU rebooted under a live link: forget its clock and re-handshake."""
        self.stats.reboots += 1
        self.clock.reset()
        self._seen_events.clear()
        self.robot = None
        self.last_status = None
        self._fail_pending(LinkDown(f'robot rebooted ({reason})'))
        self._start_handshake(now)
        self._set_state(LinkState.HANDSHAKING, reason)

    # ---- helpers ------------------------------------------------------------------------

    def _start_handshake(self, now: float) -> None:
        self._handshake = Resend(deadline=now + self.config.handshake_timeout, next_send=now,
                                 interval=HELLO_RETRY)
        self._hellos_sent = 0

    def _send(self, msg: Message, framing: int = FRAMING_V2) -> None:
        if not self.connected:
            return
        self._out.data += encode(msg, self._seq, framing)
        self._seq = (self._seq + 1) & 0xFF

    def _finish(self, p: Pending, result: Result | None = None, error: Exception | None = None) -> None:
        p.result, p.error, p.done = result, error, True
        self._out.events.append(CommandDone(p))

    def _fail_pending(self, error: Exception) -> None:
        pending, self._pending = list(self._pending.values()), {}
        for p in pending:
            self._finish(p, error=error)

    def _request_close(self, reason: str) -> None:
        """Ask the caller to close the port; it then reports lost(reason)."""
        self.close_request = reason

    def _schedule_reopen(self, reason: str, now: float) -> None:
        self.reopen_at = now + self._backoff
        self._backoff = min(self._backoff * 2, self.config.reconnect_max)
        self._set_state(LinkState.DISCONNECTED, reason)

    def _set_state(self, state: LinkState, reason: str) -> None:
        changed = state is not self.state
        self.state = state
        if changed:
            self._out.events.append(LinkOut(state, reason))
