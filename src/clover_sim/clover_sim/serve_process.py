"""The virtual robot's serving loop in a process of its own, so that it reads on time under load.

Measured (issue 12): with the serving loop as a thread of the `clover_sim` node process, the robot
saw HEARTBEATs up to 227 ms apart under two CPU hogs while the driver had sent them 100 ms apart:
the loop shares the interpreter lock with rclpy's threads, and a thread preempted while holding
it keeps the loop from running until the OS schedules that thread again. As the driver's link
does (clover_driver.link_process), the loop runs in a plain interpreter without rclpy, asks for
SCHED_FIFO (below the driver's link, clover_msgs_py.sched) when it runs at real time or slower,
and locks its memory. A serving loop faster than real time never sleeps, so it keeps normal
priority; the firmware-in-the-loop robot keeps normal scheduling (its plant follows the simulated
MCU's clock, so it needs no real-time priority to be right: clover_sim.avr.server).

`ServeProcess` is the node's side, a ChildProxy (clover_msgs_py.child_process): start() sends
the parsed `clover sim` options and returns the device path once the child serves; the child's
log lines and each jump's truth come back through the proxy's receiver thread to the node's
callbacks; redock() is a Call, stop() a request. The messages between the two are the
dataclasses below.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Callable

from clover_msgs_py import settings
from clover_msgs_py.child_process import (Call, ChildProxy, LockedSender, Reply, Stopped, child_connection,
                                          first_message, portable, run_forked)
from clover_msgs_py.errors import CloverError
from clover_msgs_py.sched import lock_memory, raise_priority

from .config import SimConfig
from .errors import SimProcessError
from .truth import JumpTruth

SERVE_PRIORITY = 5          # SCHED_FIFO, below the driver's link process (10)
REDOCK_WAIT = 1.0           # s the re-dock may take to show in the plant


# ---- the messages (node -> child: the options, then Call(Redock) and Stop; child -> node:
# Up or Failed, then Log and JumpTruth, at the end HeartbeatSummary and Stopped) ----------------

@dataclass(frozen=True)
class Up:
    """The child serves on `path`; `priority`: its scheduling."""
    path: str
    priority: str


@dataclass(frozen=True)
class Failed:
    """The child could not start serving: the error its set-up raised (SimInputError, TransportError, ...)."""
    error: CloverError


@dataclass(frozen=True)
class Log:
    """A line for the node's log."""
    text: str


@dataclass(frozen=True)
class HeartbeatSummary:
    """The HEARTBEAT intervals the robot saw (SimServer.heartbeat()), sent when serving ends."""
    figures: dict


@dataclass(frozen=True)
class Redock:
    """In a Call: the manual re-dock; the Reply's value is (success, message)."""


@dataclass(frozen=True)
class Stop:
    """Stop serving, remove the link, exit."""


# ---- the child --------------------------------------------------------------------------

def child_main(fd: int) -> None:
    """Entry point of the serving process: build the server, serve, answer requests."""
    conn = child_connection(fd)     # the node stops us (or its death: EOF / PDEATHSIG)
    send = LockedSender(conn)

    from . import sim_cli           # before the options: a prespawned child imports while the node starts
    args = first_message(conn)
    try:
        settings.from_namespace(SimConfig, args)    # bad options: refused before the fork
        # the profile in a forked copy: the model's solve (scipy.integrate) is not kept here
        profile = run_forked(lambda: sim_cli.profile_of(args))
        server = sim_cli.build(args, on_truth=send, log=lambda text: send(Log(text)), profile=profile)
    except CloverError as exc:
        send(Failed(portable(exc)))
        return
    firmware = not hasattr(server, 'fw')
    if firmware:
        # normal scheduling: the plant runs in lock-step with the simulated MCU's clock, so a
        # stall (a thread of ours preempted while holding the interpreter lock the BNO055 model
        # needs) slows the run and changes nothing in it (clover_sim.avr.server)
        priority = 'firmware in the loop: normal scheduling, plant in lock-step with the AVR clock'
    elif server.config.speed <= 1.0:
        priority = raise_priority(SERVE_PRIORITY) + lock_memory()   # before the request thread starts
    else:
        priority = f'normal (speed x{server.config.speed:g}: the loop never sleeps)'
    threading.Thread(target=requests, args=(conn, server, send), name='clover-sim-requests',
                     daemon=True).start()
    send(Up(server.transport.path, priority))
    try:
        server.run()
    finally:
        send(HeartbeatSummary(server.heartbeat()))
        server.transport.remove_link()
        server.transport.close()
        send(Stopped())
    if firmware:
        os._exit(0)      # simavr's uart_pty thread cannot be stopped cleanly from Python


def requests(conn: Connection, server, send: Callable[[object], None]) -> None:
    """The node's requests: Call(Redock) answered by Reply((success, message)); Stop."""
    plant = server.plant if hasattr(server, 'plant') else server.fw.plant
    while True:
        try:
            req = conn.recv()
        except (EOFError, OSError):
            server.stop()          # the node is gone
            return
        if type(req) is Stop:
            server.stop()
            return
        if type(req) is Call and type(req.request) is Redock:
            if plant.docked:
                send(Reply(req.token, (False, 'already docked')))
                continue
            server.request('redock')
            deadline = time.monotonic() + REDOCK_WAIT
            while time.monotonic() < deadline and not plant.docked:   # the serving loop's doing
                time.sleep(0.005)
            send(Reply(req.token, (plant.docked, 'redocked' if plant.docked else 'not landed yet')))


# ---- the node's side --------------------------------------------------------------------

class ServeProcess:
    """The virtual robot served by a child process (see the module docstring)."""

    def __init__(self, args, on_truth: Callable[[JumpTruth], None], log: Callable[[str], None]) -> None:
        self._args = args
        self._on_truth = on_truth
        self._log = log
        self._settled = threading.Event()           # up, or gone without serving
        self._proxy = ChildProxy('clover_sim.serve_process', self._on_message,
                                 lambda reason: SimProcessError(f'the virtual robot process {reason}'),
                                 'clover-sim', on_end=self._settled.set)
        self._up = False
        self._failed: CloverError | None = None
        self.path = ''
        self.priority = ''
        self.heartbeat: dict = {'n': 0}

    def start(self, timeout: float = 60.0) -> str:
        """Start the child and wait until it serves; its device path. Raises the child's own
        error (SimInputError, TransportError, ...), or SimProcessError if it dies or stays silent."""
        self._proxy.start(self._args)
        if not self._settled.wait(timeout) or not self._up:
            self.stop()
            if self._failed is not None:
                raise self._failed
            raise SimProcessError(f'the virtual robot process did not start serving in {timeout:g} s')
        return self.path

    @property
    def serving(self) -> bool:
        """Up and not stopped: the child serves the link."""
        return self._up and not self._proxy.ended.is_set()

    def redock(self, timeout: float = REDOCK_WAIT + 2.0) -> tuple[bool, str]:
        """Ask for the manual re-dock; (success, message) as the sim/redock service answers."""
        reply = self._proxy.call(Redock(), timeout)
        if reply is None or reply.error is not None:
            return False, 'the virtual robot did not answer'
        return reply.value

    def stop(self, timeout: float = 5.0) -> None:
        """The child stops serving, removes its link and exits; no callback runs after this."""
        self._proxy.stop(Stop(), timeout)

    def _on_message(self, msg) -> None:
        kind = type(msg)
        if kind is Up:
            self.path, self.priority, self._up = msg.path, msg.priority, True
            self._settled.set()
        elif kind is Log:
            self._log(msg.text)
        elif kind is JumpTruth:
            self._on_truth(msg)
        elif kind is HeartbeatSummary:
            self.heartbeat = msg.figures
        elif kind is Failed:
            self._failed = msg.error


if __name__ == '__main__':
    # by its module's name, not as __main__: the messages pickle as clover_sim.serve_process.*
    from clover_sim.serve_process import child_main as main
    main(int(sys.argv[1]))
