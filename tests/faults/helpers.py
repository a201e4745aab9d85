"""Helpers of the fault campaign (tests/faults): driver processes, diagnostics, a pty relay, timing.

Everything here runs on loopback or on pseudo-terminals; every process and thread it starts is
stopped by its context manager.
"""
from __future__ import annotations

import os
import re
import select
import threading
import time
import tty
from pathlib import Path

from ..ros_harness import diag_values


def diag_after(msgs: list, t_ns: int) -> dict:
    """diag_values of the arrays stamped after t_ns (system clock); {} if none yet."""
    later = [a for a in msgs if a.header.stamp.sec * 10**9 + a.header.stamp.nanosec > t_ns]
    return diag_values(later)


def link_back_times(sim_stderr: str) -> list[float]:
    """Simulation times (s) at which the sim reopened its link ('sim: link back at t=...')."""
    return [float(x) for x in re.findall(r'link back at t=([0-9.]+) s', sim_stderr)]


def link_drop_times(sim_stderr: str) -> list[float]:
    return [float(x) for x in re.findall(r'link dropped at t=([0-9.]+) s', sim_stderr)]


def child_pids(pid: int) -> list[int]:
    """Direct children of `pid` (from /proc)."""
    out = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(')', 1)[1].split()[1])
        if ppid == pid:
            out.append(int(entry.name))
    return out


def cmdline(pid: int) -> list[str]:
    try:
        return (Path('/proc') / str(pid) / 'cmdline').read_bytes().decode(errors='replace').split('\0')
    except OSError:
        return []


def summary(values: list[float], unit: str = 'ms', scale: float = 1e3) -> str:
    """'min / median / max' of values (s) in `unit`."""
    v = sorted(values)
    med = v[len(v) // 2] if len(v) % 2 else (v[len(v) // 2 - 1] + v[len(v) // 2]) / 2
    return f'{v[0] * scale:.0f} / {med * scale:.0f} / {v[-1] * scale:.0f} {unit} (n={len(v)})'


class PtyRelay:
    """A pty the driver opens, relayed byte for byte to the sim's pty, with garbage injected.

    When the driver first writes (its flush byte / HELLO, i.e. after its open flushed the input
    buffer, before the handshake), `garbage_to_pc` is written to the driver and `garbage_to_robot`
    to the robot ahead of the driver's bytes. Counts what it injected.
    """

    def __init__(self, robot_port: str, garbage_to_pc: bytes, garbage_to_robot: bytes = b'') -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave            # held open: the driver's close does not hang the pty up
        os.set_blocking(self.master, False)
        self.robot = os.open(robot_port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.robot)
        self.garbage_to_pc, self.garbage_to_robot = garbage_to_pc, garbage_to_robot
        self.injected_at: float | None = None
        self.to_robot = self.to_pc = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> 'PtyRelay':
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(2)
        for fd in (self.master, self._slave, self.robot):
            try:
                os.close(fd)
            except OSError:
                pass

    @staticmethod
    def _write_all(fd: int, data: bytes) -> None:
        while data:
            try:
                n = os.write(fd, data)
                data = data[n:]
            except BlockingIOError:
                select.select([], [fd], [], 0.05)

    def _run(self) -> None:
        while not self._stop.is_set():
            r, _, _ = select.select([self.master, self.robot], [], [], 0.05)
            if self.master in r:
                try:
                    data = os.read(self.master, 4096)
                except (BlockingIOError, OSError):
                    data = b''
                if data:
                    if self.injected_at is None:
                        self.injected_at = time.monotonic()
                        self._write_all(self.master, self.garbage_to_pc)
                        self._write_all(self.robot, self.garbage_to_robot)
                    self._write_all(self.robot, data)
                    self.to_robot += len(data)
            if self.robot in r:
                try:
                    data = os.read(self.robot, 4096)
                except (BlockingIOError, OSError):
                    data = b''
                if data and self.injected_at is not None:
                    self._write_all(self.master, data)
                    self.to_pc += len(data)
