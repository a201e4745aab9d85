"""The serial link to the robot as a pure-Python core (no rclpy): connect, handshake, stream.

One I/O thread owns the port: it reads and deframes, answers the protocol's timing duties
(heartbeat, command retransmission, silence detection) and reconnects with backoff. Other
threads call `command()`, which blocks until the ACK (or LinkDown / CommandTimeout). Decoded
data reaches the caller through a `LinkListener`, called on the I/O thread.
"""
from __future__ import annotations

import enum
import logging
import random
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import serial

from clover_msgs_py.protocol import (FRAMING_V1, FRAMING_V2, PROTOCOL_VERSION, Ack, Deframer, Event, EventKind, Frame,
                                     Heartbeat, Hello, HelloReply, ImuAux, ImuSample, Message,
                                     ReelStop, Result, SatFlag, Status, StreamConfig, StreamField,
                                     TimeEcho, encode)

from .clock import ClockSync
from .config import DriverConfig
from .errors import CommandTimeout, LinkDown

log = logging.getLogger(__name__)
READ_TIMEOUT = 0.01          # s: the I/O loop's tick when the line is quiet
SAT_ACCEL = SatFlag.ACCEL_X | SatFlag.ACCEL_Y | SatFlag.ACCEL_Z


class LinkState(enum.Enum):
    """Where the link is: only UP carries commands."""
    DISCONNECTED = 'disconnected'
    HANDSHAKING = 'handshaking'
    UP = 'up'
    VERSION_MISMATCH = 'version_mismatch'   # connected, but the firmware speaks another version
    STOPPED = 'stopped'


class LinkListener(Protocol):
    """Receives what the link decodes; every method is called on the I/O thread."""

    def on_imu(self, sample: ImuSample, stamp_ns: int) -> None: ...
    def on_aux(self, aux: ImuAux, stamp_ns: int) -> None: ...
    def on_status(self, status: Status) -> None: ...
    def on_event(self, event: Event, stamp_ns: int) -> None: ...
    def on_link(self, state: LinkState, reason: str) -> None: ...


@dataclass
class LinkStats:
    """Counters the driver reports in /diagnostics (the Deframer's are in `deframer`)."""
    connects: int = 0
    reconnects: int = 0          # successful handshakes after a loss
    losses: int = 0
    reboots: int = 0             # boot id changed
    imu_frames: int = 0
    unstamped_imu: int = 0       # IMU frames before any clock estimate (not published)
    accel_saturated: int = 0
    events: int = 0
    duplicate_events: int = 0
    commands: int = 0
    retransmissions: int = 0
    command_timeouts: int = 0
    handler_errors: int = 0      # exceptions raised while handling a frame (logged)
    last_loss_reason: str = ''


@dataclass
class _Pending:
    msg: Message
    deadline: float
    next_send: float
    done: threading.Event = field(default_factory=threading.Event)
    result: Result | None = None
    error: Exception | None = None
    on_done: Callable[['_Pending'], None] | None = None


class RobotLink:
    """The connection to one robot on one pyserial URL; start() once, stop() at the end."""

    def __init__(self, config: DriverConfig, listener: LinkListener,
                 clock_ns: Callable[[], int] = time.time_ns,
                 opener: Callable[..., serial.SerialBase] = serial.serial_for_url) -> None:
        self.config = config
        self._listener = listener
        self._clock_ns = clock_ns
        self._opener = opener
        self.clock = ClockSync(asymmetry_ns=config.clock_asymmetry * 1e9)
        self.deframer = Deframer()
        self.stats = LinkStats()
        self.state = LinkState.DISCONNECTED
        self.robot: HelloReply | None = None
        self.last_status: Status | None = None
        self._port: serial.SerialBase | None = None
        self._lock = threading.Lock()          # guards _pending, _next_id, _seq, writes
        self._pending: dict[tuple[int, int], _Pending] = {}
        self._next_id = random.randrange(1, 0xFFFF)
        self._seq = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seen_events: dict[tuple[int, int], None] = {}
        self._nonce = 0
        self._last_rx = 0.0
        self._handshake_deadline = 0.0
        self._next_hello = 0.0
        self._hellos_sent = 0            # HELLOs of this handshake attempt (the 2nd on adds a v1 one)
        self._next_heartbeat = 0.0
        self._backoff = config.reconnect_min
        self._reopen_at = 0.0
        self._lost_since_up = False      # a loss happened after the last UP: next UP is a reconnect
        self._ups = 0
        self._loss_on_write: str | None = None
        self._hello_waiters: list[threading.Event] = []

    # ---- public API ---------------------------------------------------------------------

    def start(self) -> None:
        """Start the I/O thread; it connects (and reconnects) on its own."""
        self._thread = threading.Thread(target=self._run, name='clover-link', daemon=True)
        self._thread.start()

    def stop(self, stop_reel: bool = True) -> None:
        """Stop the reel (best effort, when up), close the port and end the I/O thread."""
        if stop_reel and self.state is LinkState.UP:
            try:
                self.command(lambda cid: ReelStop(cid), timeout=0.5)
            except (LinkDown, CommandTimeout):
                pass
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close('driver stopped')
        self._set_state(LinkState.STOPPED, 'driver stopped')

    def command(self, build: Callable[[int], Message], timeout: float | None = None) -> Result:
        """Send the command `build(cmd_id)` until acked; return its Result.

        Raises LinkDown when the link is not up (or drops meanwhile), CommandTimeout when no ACK
        came within `timeout` (default: command_timeout), retransmissions included.
        """
        if self.state is not LinkState.UP:
            raise LinkDown(f'link is {self.state.value}')
        pending = self._submit(build, timeout if timeout is not None else self.config.command_timeout)
        pending.done.wait(pending.deadline - time.monotonic() + 0.5)
        if pending.error is not None:
            raise pending.error
        if pending.result is None:
            raise CommandTimeout(f'{type(pending.msg).__name__}: no ACK in time')
        return pending.result

    def ping(self, timeout: float = 1.0) -> tuple[HelloReply, float]:
        """HELLO round trip on the live link: (robot's reply, round-trip time in s)."""
        if self.state not in (LinkState.UP, LinkState.VERSION_MISMATCH):
            raise LinkDown(f'link is {self.state.value}')
        waiter = threading.Event()
        with self._lock:
            self._hello_waiters.append(waiter)
        t0 = time.monotonic()
        self._send(Hello(PROTOCOL_VERSION, self._nonce))
        if not waiter.wait(timeout) or self.robot is None:
            raise CommandTimeout('no HELLO_REPLY in time')
        return self.robot, time.monotonic() - t0

    # ---- the I/O thread -----------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            if self._port is None:
                if now >= self._reopen_at:
                    self._open()
                else:
                    self._stop.wait(min(0.05, self._reopen_at - now))
                continue
            try:
                data = self._port.read(self._port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                # TypeError/AttributeError: pyserial's posix read after the fd vanished
                self._lose(f'read failed: {exc}')
                continue
            if data:
                t_rx = self._clock_ns()
                self._last_rx = time.monotonic()
                for frame in self.deframer.feed(data):
                    try:
                        self._handle(frame, t_rx)
                    except Exception:   # noqa: BLE001 - a listener bug must not kill the link
                        self.stats.handler_errors += 1
                        log.exception('error while handling %s', type(frame.message).__name__)
            self._tick(time.monotonic())

    def _open(self) -> None:
        cfg = self.config
        try:
            port = self._opener(cfg.port, baudrate=cfg.baud, timeout=READ_TIMEOUT,
                                write_timeout=0.5, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._schedule_reopen(f'cannot open {cfg.port}: {exc}')
            return
        self._port = port
        self.stats.connects += 1
        self.deframer.reset()
        now = time.monotonic()
        self._last_rx = now
        self._handshake_deadline = now + cfg.handshake_timeout
        self._next_hello = now
        self._hellos_sent = 0
        self._nonce = random.getrandbits(32)
        self._set_state(LinkState.HANDSHAKING, f'opened {cfg.port}')
        self._write(b'\x00')     # flush a partial frame the robot may hold from before

    def _tick(self, now: float) -> None:
        """Timing duties: handshake retries, heartbeat, retransmissions, silence detection."""
        cfg = self.config
        if self.state is LinkState.HANDSHAKING:
            if now >= self._handshake_deadline:
                self._lose('no HELLO_REPLY (handshake timeout)')
                return
            if now >= self._next_hello:
                if self._hellos_sent:
                    # no answer yet: perhaps a protocol-1 robot, deaf to v2 frames; a v1-framed
                    # HELLO gets its HELLO_REPLY (with its version), so the refusal is clear. It
                    # goes first: a v2 robot takes the v2 HELLO after it as the one that counts.
                    self._send(Hello(PROTOCOL_VERSION, self._nonce), FRAMING_V1)
                self._send(Hello(PROTOCOL_VERSION, self._nonce))
                self._hellos_sent += 1
                self._next_hello = now + 0.2
            return
        if self.state not in (LinkState.UP, LinkState.VERSION_MISMATCH):
            return
        if now - self._last_rx > cfg.link_timeout:
            self._lose(f'no valid frame for {cfg.link_timeout:.2f} s')
            return
        if now >= self._next_heartbeat:
            self._send(Heartbeat(self._clock_ns()))
            self._next_heartbeat = now + 1.0 / cfg.heartbeat_rate
        expired = []
        with self._lock:
            for key, p in self._pending.items():
                if now >= p.deadline:
                    expired.append(key)
                elif now >= p.next_send:
                    if p.next_send > 0:
                        self.stats.retransmissions += 1
                    p.next_send = now + cfg.retransmit_interval
                    self._send_locked(p.msg)
            done = [self._pending.pop(k) for k in expired]
        for p in done:
            self.stats.command_timeouts += 1
            self._finish(p, error=CommandTimeout(f'{type(p.msg).__name__}: no ACK in time'))

    def _handle(self, frame: Frame, t_rx: int) -> None:
        msg = frame.message
        if isinstance(msg, ImuSample):
            self._on_imu(msg, t_rx)
        elif isinstance(msg, TimeEcho):
            unwrap = self.clock.unwrap
            self.clock.add_exchange(msg.pc_time_ns, unwrap(msg.mcu_rx_us), unwrap(msg.mcu_tx_us), t_rx)
        elif isinstance(msg, Ack):
            self._on_ack(msg)
        elif isinstance(msg, ImuAux):
            stamp = self._stamp(msg.t_us, t_rx)
            if stamp is not None:
                self._listener.on_aux(msg, stamp)
        elif isinstance(msg, Status):
            self._on_status(msg)
        elif isinstance(msg, Event):
            self._on_event(msg, t_rx)
        elif isinstance(msg, HelloReply):
            self._on_hello_reply(msg, frame.framing)

    def _stamp(self, t_us: int, t_rx: int) -> int | None:
        t_mcu = self.clock.unwrap(t_us)
        self.clock.add_arrival(t_mcu, t_rx)
        return self.clock.to_pc_ns(t_mcu)

    def _on_imu(self, sample: ImuSample, t_rx: int) -> None:
        self.stats.imu_frames += 1
        if sample.sat & SAT_ACCEL:
            self.stats.accel_saturated += 1
        stamp = self._stamp(sample.t_us, t_rx)
        if stamp is None:
            self.stats.unstamped_imu += 1
            return
        self._listener.on_imu(sample, stamp)

    def _on_ack(self, ack: Ack) -> None:
        with self._lock:
            p = self._pending.pop((ack.cmd_type, ack.cmd_id), None)
        if ack.result == Result.VERSION and self.state is LinkState.UP:
            # the robot took a stray protocol-1 HELLO (our probe) after the v2 one: shake again
            self._fail_pending(LinkDown('robot refused a command with VERSION: re-handshaking'))
            now = time.monotonic()
            self._handshake_deadline = now + self.config.handshake_timeout
            self._next_hello = now
            self._hellos_sent = 0
            self._set_state(LinkState.HANDSHAKING, 'robot answered VERSION: handshake again')
        if p is not None:
            self._finish(p, result=Result(ack.result) if ack.result in Result._value2member_map_
                         else Result.UNKNOWN)

    def _on_status(self, status: Status) -> None:
        if self.robot is not None and status.boot_id != self.robot.boot_id:
            self._on_reboot('STATUS carries a new boot id')
            return
        self.last_status = status
        self._listener.on_status(status)

    def _on_event(self, event: Event, t_rx: int) -> None:
        boot = self.robot.boot_id if self.robot else 0
        key = (boot, event.event_id)
        stamp = self._stamp(event.t_us, t_rx)
        if key in self._seen_events:
            self.stats.duplicate_events += 1
            return
        self._seen_events[key] = None
        if len(self._seen_events) > 512:
            self._seen_events.pop(next(iter(self._seen_events)))
        self.stats.events += 1
        if event.kind == EventKind.LATCH_RELEASE and self.state is LinkState.UP:
            # the firmware stops the reel at release; say so again in case that was missed
            self._submit(lambda cid: ReelStop(cid), self.config.command_timeout)
        self._listener.on_event(event, stamp if stamp is not None else t_rx)

    def _on_hello_reply(self, reply: HelloReply, framing: int = FRAMING_V2) -> None:
        if framing == FRAMING_V1 and reply.proto_version == PROTOCOL_VERSION:
            return    # a robot of our version answering our v1 probe; its v2 answer counts
        previous = self.robot
        if previous is not None and previous.boot_id != reply.boot_id:
            self.stats.reboots += 1
            self.clock.reset()
            self._seen_events.clear()
        self.robot = reply
        with self._lock:
            waiters, self._hello_waiters = self._hello_waiters, []
        for waiter in waiters:
            waiter.set()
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
        self._next_heartbeat = 0.0
        self._set_state(LinkState.UP, f'robot firmware {reply.fw_major}.{reply.fw_minor}.{reply.fw_patch}, '
                                      f'boot id {reply.boot_id:08x}')
        self._submit(lambda cid: StreamConfig(cid, self.config.imu_rate, int(StreamField.ALL)),
                     self.config.command_timeout)

    def _on_reboot(self, reason: str) -> None:
        """The MCU rebooted under a live link: forget its clock and re-handshake."""
        self.stats.reboots += 1
        self.clock.reset()
        self._seen_events.clear()
        self.robot = None
        self._fail_pending(LinkDown(f'robot rebooted ({reason})'))
        now = time.monotonic()
        self._handshake_deadline = now + self.config.handshake_timeout
        self._next_hello = now
        self._hellos_sent = 0
        self._set_state(LinkState.HANDSHAKING, reason)

    # ---- commands and writes ------------------------------------------------------------

    def _submit(self, build: Callable[[int], Message], timeout: float) -> _Pending:
        with self._lock:
            cmd_id = self._next_id
            self._next_id = self._next_id % 0xFFFF + 1
            msg = build(cmd_id)
            p = _Pending(msg, deadline=time.monotonic() + timeout, next_send=0.0)
            self._pending[(int(msg.TYPE), cmd_id)] = p
            self.stats.commands += 1
            self._send_locked(msg)
            p.next_send = time.monotonic() + self.config.retransmit_interval
        return p

    def _finish(self, p: _Pending, result: Result | None = None, error: Exception | None = None) -> None:
        p.result, p.error = result, error
        p.done.set()

    def _fail_pending(self, error: Exception) -> None:
        with self._lock:
            pending, self._pending = list(self._pending.values()), {}
        for p in pending:
            self._finish(p, error=error)

    def _send(self, msg: Message, framing: int = FRAMING_V2) -> None:
        with self._lock:
            self._send_locked(msg, framing)

    def _send_locked(self, msg: Message, framing: int = FRAMING_V2) -> None:
        wire = encode(msg, self._seq, framing)
        self._seq = (self._seq + 1) & 0xFF
        self._write(wire)

    def _write(self, data: bytes) -> None:
        port = self._port
        if port is None:
            return
        try:
            port.write(data)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            self._loss_on_write = f'write failed: {exc}'
            try:
                port.close()      # the I/O thread's next read fails and handles the loss
            except Exception:     # noqa: BLE001 - closing a broken port may raise anything
                pass

    # ---- losing and reopening -----------------------------------------------------------

    def _lose(self, reason: str) -> None:
        reason = self._loss_on_write or reason
        self._loss_on_write = None
        self._lost_since_up = self._ups > 0
        self.stats.losses += 1
        self.stats.last_loss_reason = reason
        self._close(reason)
        self._fail_pending(LinkDown(f'link lost: {reason}'))
        self._schedule_reopen(reason)

    def _schedule_reopen(self, reason: str) -> None:
        self._reopen_at = time.monotonic() + self._backoff
        self._backoff = min(self._backoff * 2, self.config.reconnect_max)
        self._set_state(LinkState.DISCONNECTED, reason)

    def _close(self, reason: str) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:     # noqa: BLE001 - closing a broken port may raise anything
                pass

    def _set_state(self, state: LinkState, reason: str) -> None:
        changed = state is not self.state
        self.state = state
        if changed:
            self._listener.on_link(state, reason)
