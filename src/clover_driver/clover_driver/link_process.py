"""The robot link in its own process, so that its timing duties never wait for the node's GIL.

Measured (issue 12): with the link's I/O thread inside the node process, two CPU hogs made the
driver send heartbeats up to 575 ms apart (the robot's watchdog trips at 300 ms). The I/O
thread itself needs little CPU, but it shares the interpreter lock with the threads that build
and publish ROS messages; when the OS preempts one of those while it holds the lock, the I/O
thread cannot run until it is scheduled again. In a process of its own (no rclpy, one busy
thread) the I/O thread only waits for the OS; the process asks for SCHED_FIFO (clover_msgs_py.sched)
so that even a machine loaded by other programs wakes it on time.

`LinkProcess` is the node's `Link`: start, stop, command, ping, state, last_status, snapshot.
The child runs a RobotLink whose events go, in batches from its I/O thread, through a pipe to
the receiver thread of a ChildProxy (clover_msgs_py.child_process) here, which calls the node's
`LinkListener`. What crosses the pipe: clover_driver.link_messages.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import pickle
import socket
import struct
import sys
import threading
import time
from typing import Callable, Protocol

from clover_msgs_py.child_process import Call, ChildProxy, Reply, Stopped, child_connection, first_message
from clover_msgs_py.protocol import (MESSAGE_TYPES, AccelSample, Deframer, Event, Heartbeat, HelloReply, ImuAux,
                                     ImuSample, Message, Result, Status, TimeEcho, encode)
from clover_msgs_py.sched import lock_memory, raise_priority

from .config import DriverConfig
from .errors import CommandTimeout, LinkDown
from .link_messages import SNAPSHOT_EVERY, Command, LinkSnapshot, Ping, Samples, Stop
from .robot_link import RobotLink
from .session import AuxOut, CommandDone, EventOut, HelloOut, ImuOut, LinkOut, LinkState, LinkStats, StatusOut

log = logging.getLogger(__name__)


class LinkListener(Protocol):
    """Receives what the link decodes; every method is called on the link's receiver thread, in order."""

    def on_imu(self, sample: ImuSample | AccelSample, stamp_ns: int) -> None: ...   # AccelSample: jump capture
    def on_aux(self, aux: ImuAux, stamp_ns: int) -> None: ...
    def on_status(self, status: Status) -> None: ...
    def on_event(self, event: Event, stamp_ns: int) -> None: ...
    def on_link(self, state: LinkState, reason: str) -> None: ...


class Link(Protocol):
    """What the driver node uses of its robot link; `state` and `last_status` are live (each
    link event updates them; `last_status` is None until the current link hears a STATUS), the
    rest of /diagnostics comes in `snapshot()`."""
    state: LinkState
    last_status: Status | None

    def start(self) -> None: ...
    def stop(self, stop_reel: bool = True) -> None: ...
    def command(self, build: Callable[[int], Message], timeout: float | None = None) -> Result: ...
    def ping(self, timeout: float = 1.0) -> tuple[HelloReply, float]: ...
    def snapshot(self) -> LinkSnapshot: ...


def deliver(listener: LinkListener, ev) -> None:
    """Call the listener method that matches one session event (data and link events)."""
    if isinstance(ev, AuxOut):
        listener.on_aux(ev.aux, ev.stamp_ns)
    elif isinstance(ev, StatusOut):
        listener.on_status(ev.status)
    elif isinstance(ev, EventOut):
        listener.on_event(ev.event, ev.stamp_ns)
    elif isinstance(ev, LinkOut):
        listener.on_link(ev.state, ev.reason)
    elif isinstance(ev, ImuOut):
        listener.on_imu(ev.sample, ev.stamp_ns)


def ping_until(replied: threading.Event, send: Callable[[], None], timeout: float, resend: float) -> float:
    """Send a HELLO every `resend` s until `replied` is set (a lossy link loses replies, as it
    loses ACKs: commands are retransmitted too); the time of the last send, from which the
    round trip is counted (HELLO_REPLY carries no nonce: after a lost reply it is the last
    HELLO's). CommandTimeout after `timeout` s."""
    deadline = time.monotonic() + timeout
    while True:
        t_sent = time.monotonic()
        send()
        if replied.wait(max(0.0, min(resend, deadline - t_sent))):
            return t_sent
        if time.monotonic() >= deadline:
            raise CommandTimeout('no HELLO_REPLY in time')


# ---- the child --------------------------------------------------------------------------

def child_main(fd: int) -> None:
    """Entry point of the link process: a RobotLink, requests from the pipe, events to it."""
    conn = child_connection(fd)     # the node stops us (or its death: EOF / PDEATHSIG)
    warm_up()                       # before the configuration: a prespawned child does it while the node starts
    config = first_message(conn)
    priority = raise_priority()        # before the threads start: they inherit it
    priority += lock_memory()
    last_snap = [0.0]
    outbox = Outbox(fd)

    pending: list = []          # messages not yet posted, in order
    since = [0.0]               # when the oldest pending IMU sample came
    sink_lock = threading.Lock()
    batch = config.imu_batch     # s (DriverConfig.imu_batch)

    def sink(events: list) -> None:
        # called on every pass of the I/O loop (at least every MAX_WAIT = 20 ms). IMU samples wait
        # up to config.imu_batch before they go, so that the node wakes for a few at a time (fewer
        # wakeups in the node and its subscribers); anything else goes at once, with them
        with sink_lock:    # the I/O thread, and the main thread submitting a command
            now = time.monotonic()
            urgent = False
            for ev in events:
                if type(ev) is ImuOut:
                    if not pending:
                        since[0] = now
                    capture = type(ev.sample) is AccelSample
                    group = pending[-1] if pending else None
                    if type(group) is not tuple or group[0] is not capture:
                        group = (capture, [])      # a Samples as it goes on the pipe (Samples.wire)
                        pending.append(group)
                    group[1].append((ev.stamp_ns, tuple(ev.sample.__dict__.values())))   # Samples' row
                    continue
                urgent = True
                if isinstance(ev, CommandDone):
                    p = ev.pending
                    if isinstance(p.token, int):        # the node's Call (else the session's own)
                        pending.append(Reply(p.token, p.result, p.error))
                else:
                    pending.append(ev)
            snap = any(isinstance(ev, LinkOut) for ev in events) or now - last_snap[0] > SNAPSHOT_EVERY
            if snap:
                last_snap[0] = now
                pending.append(link.snapshot(priority))
            if pending and (urgent or snap or now - since[0] >= batch):
                post(pending[:])
                pending.clear()

    post = outbox.post
    link = RobotLink(config, sink)
    link.start()
    stop_reel = True
    try:
        while True:
            try:
                req = conn.recv()
            except (EOFError, OSError):
                stop_reel = True
                break
            if type(req) is Call:           # a Command: its Reply comes with the CommandDone
                cmd: Command = req.request
                link.submit(lambda cid, t=cmd.template: dataclasses.replace(t, cmd_id=cid), cmd.timeout, req.token)
            elif type(req) is Ping:
                link.send_ping()
            elif type(req) is Stop:
                stop_reel = req.stop_reel
                break
    finally:
        link.stop(stop_reel=stop_reel)
        post(pending + [link.snapshot(priority), Stopped()])
        outbox.close(timeout=5.0)
        try:
            conn.close()
        except OSError:
            pass


class Outbox:
    """The child's events to the node, written by the I/O thread itself while the pipe takes
    them (a non-blocking send: no thread hand-off per IMU sample, measured 1.7 % of a core for
    the hand-off alone); what the pipe cannot take at once (the node lags on a loaded machine)
    goes to a writer thread, so the I/O thread never waits. The bytes are those of
    multiprocessing's Connection.send (length prefix, pickle): the node reads with Connection."""

    def __init__(self, fd: int) -> None:
        self._sock = socket.socket(fileno=os.dup(fd))
        self._lock = threading.Lock()
        self._backlog: list[bytes] = []     # bytes not yet written, in order
        self._busy = False                  # the writer thread holds bytes it is writing
        self._closing = False
        self._wake = threading.Event()
        self._gone = False                  # the node's end is closed: nothing to deliver to
        self._writer = threading.Thread(target=self._write_backlog, name='clover-link-writer', daemon=True)
        self._writer.start()

    def post(self, item) -> None:
        payload = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        data = struct.pack('!i', len(payload)) + payload
        with self._lock:
            if self._gone:
                return
            if self._backlog or self._busy:
                self._backlog.append(data)
                self._wake.set()
                return
            try:
                n = self._sock.send(data, socket.MSG_DONTWAIT)
            except BlockingIOError:
                n = 0
            except OSError:
                self._gone = True
                return
            if n < len(data):
                self._backlog.append(data[n:])
                self._wake.set()

    def _write_backlog(self) -> None:
        while True:
            self._wake.wait()
            with self._lock:
                if not self._backlog:
                    self._wake.clear()
                    if self._closing:
                        return
                    continue
                chunk = b''.join(self._backlog)
                self._backlog.clear()
                self._busy = True
            try:
                self._sock.sendall(chunk)
            except OSError:
                with self._lock:
                    self._gone = True
                    self._backlog.clear()
            with self._lock:
                self._busy = False

    def close(self, timeout: float) -> None:
        """Write what is left (up to `timeout` s), then close this end's duplicate."""
        with self._lock:
            self._closing = True
            self._wake.set()
        self._writer.join(timeout)
        self._sock.close()


def warm_up() -> None:
    """Run every code path of the I/O thread once before it has timing duties: the first call of
    each loads code (numpy's LAPACK for the clock fit, pickling, the codec) and, while the other
    nodes start, such page faults took 100-250 ms (measured: late heartbeats only at start-up)."""
    from .clock import ClockSync
    d = Deframer()
    for cls in MESSAGE_TYPES.values():
        d.feed(encode(cls(*([0] * len(cls.FIELDS)))))
    clock = ClockSync()
    for k in range(40):
        t_ns = 10**18 + k * 10**8
        clock.add_exchange(t_ns, k * 100_000, k * 100_000 + 50, t_ns + 2_000_000)
        clock.add_arrival(k * 100_000, t_ns + 1_000_000)
    clock.to_pc_ns(4_000_000)
    sample = ImuSample(*([1] * len(ImuSample.FIELDS)))
    pickle.loads(pickle.dumps([Samples(False, [(1, tuple(sample.__dict__.values()))]).wire(), LinkOut(LinkState.UP, 'x'),
                               Heartbeat(1), TimeEcho(1, 2, 3), LinkSnapshot(stats=LinkStats()),
                               Reply(1, Result.OK), Reply(2, error=LinkDown('x'))]))


# ---- the node's side --------------------------------------------------------------------

class LinkProcess:
    """The node's Link, the RobotLink itself in a child process (see the module docstring)."""

    def __init__(self, config: DriverConfig, listener: LinkListener) -> None:
        self.config = config
        self._listener = listener
        self._proxy = ChildProxy('clover_driver.link_process', self._on_message,
                                 lambda reason: LinkDown(f'link process {reason}'), 'clover-link')
        self._hello_waiters: list[tuple[threading.Event, list]] = []
        self._lock = threading.Lock()
        self._handler_errors = 0           # listener exceptions here (the child counts its own)
        self._snapshot = LinkSnapshot()
        self.state = LinkState.DISCONNECTED
        self.last_status: Status | None = None

    def start(self) -> None:
        self._proxy.start(self.config)

    def stop(self, stop_reel: bool = True) -> None:
        """The child stops the reel (when up), closes the port and exits; the listener is not
        called any more when this returns."""
        self._proxy.stop(Stop(stop_reel))

    def snapshot(self) -> LinkSnapshot:
        """The child's last snapshot with the live state, the newest STATUS and this side's
        handler errors added."""
        snap = self._snapshot
        errors = snap.stats.handler_errors + self._handler_errors + self._proxy.handler_errors
        return dataclasses.replace(snap, state=self.state, last_status=self.last_status or snap.last_status,
                                   stats=dataclasses.replace(snap.stats, handler_errors=errors))

    # ---- requests -----------------------------------------------------------------------

    def command(self, build: Callable[[int], Message], timeout: float | None = None) -> Result:
        """`build(cmd_id)` sent until acked, its Result; LinkDown (not up, lost meanwhile, the
        link process gone) / CommandTimeout (no ACK in `timeout`, default command_timeout)."""
        if self.state is not LinkState.UP:
            raise LinkDown(f'link is {self.state.value}')
        timeout = timeout if timeout is not None else self.config.command_timeout
        template = build(0)
        reply = self._proxy.call(Command(template, timeout), timeout + 1.0)
        if reply is None:
            raise CommandTimeout(f'{type(template).__name__}: no ACK in time')
        return reply.get()

    def ping(self, timeout: float = 1.0) -> tuple[HelloReply, float]:
        """HELLO round trip on the live link: (robot's reply, round-trip time in s)."""
        if self.state not in (LinkState.UP, LinkState.VERSION_MISMATCH):
            raise LinkDown(f'link is {self.state.value}')
        waiter = (threading.Event(), [None])
        with self._lock:
            self._hello_waiters.append(waiter)
        t_sent = ping_until(waiter[0], lambda: self._proxy.send(Ping()), timeout, self.config.retransmit_interval)
        return waiter[1][0], time.monotonic() - t_sent

    # ---- messages from the child (the proxy's receiver thread) -------------------------------

    def _on_message(self, msg) -> None:
        kind = type(msg)
        if kind is tuple:                  # a Samples (link_messages: the only tuple on the pipe)
            on_imu = self._listener.on_imu
            for sample, stamp_ns in Samples.from_wire(msg).samples():
                try:
                    on_imu(sample, stamp_ns)
                except Exception:   # noqa: BLE001 - a listener bug must not kill the receiver
                    self._handler_errors += 1
                    log.exception('error while handling %s', type(sample).__name__)
            return
        if kind is LinkSnapshot:
            self._snapshot = msg
            return
        if kind is HelloOut:
            with self._lock:
                waiters, self._hello_waiters = self._hello_waiters, []
            for event, box in waiters:
                box[0] = msg.reply
                event.set()
            return
        if kind is StatusOut:
            self.last_status = msg.status
        elif kind is LinkOut:
            self.state = msg.state
            if msg.state is not LinkState.UP:
                self.last_status = None   # as the child's LinkProtocol: stale once the link is lost
        try:
            deliver(self._listener, msg)
        except Exception:   # noqa: BLE001 - as above
            self._handler_errors += 1
            log.exception('error while handling %s', kind.__name__)


if __name__ == '__main__':
    # by its module's name, not as __main__: what it pickles is named as the node's side imports it
    from clover_driver.link_process import child_main as main
    main(int(sys.argv[1]))
