"""Shared helpers for tests that run real ROS nodes: an in-process client and node processes.

`ros_domain()` gives each test its own ROS_DOMAIN_ID (derived from the run's), so a node left
over from one test can never answer another. `RosClient` is the operator CLI's own client
(clover_bringup.ros_client.OperatorClient) in the test's domain. `NodeProcess` runs a node as a subprocess with its output in a file
and stops it with SIGINT (then SIGKILL) so that a failing test never leaves it running.
`clover(domain, ...)` runs one `clover` command as a subprocess (for what talks to a ROS graph
or is about the process: signals, exit on a dead stack); `clover_here(...)` runs it in this
process (offline files, argument errors, help), with the same exit status and output.
"""
from __future__ import annotations

import itertools
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import pytest

from clover_bringup.cli import main as clover_main
from clover_bringup.ros_client import OperatorClient
from clover_msgs_py.dds_env import loopback_env

from cli_capture import run_captured

_domains = itertools.count()


def ros_domain() -> int:
    """A ROS_DOMAIN_ID for one test, from this pytest process's share (CLOVER_TEST_DOMAINS, set by
    conftest.py: 1-100, or one xdist worker's part), different from the previous tests' of this run
    until the share is used up (99 tests alone, 49 with two workers)."""
    lo, hi = (int(x) for x in os.environ.get('CLOVER_TEST_DOMAINS', '1-100').split('-'))
    base = int(os.environ.get('ROS_DOMAIN_ID', str(lo)))
    return lo + (base - lo + 1 + next(_domains)) % (hi - lo + 1)


def ros_env(domain: int, **extra: str) -> dict[str, str]:
    """Environment for a node process in `domain`, on loopback (the shipped profile: dds_env)."""
    env = dict(os.environ)
    env.pop('ROS_STATIC_PEERS', None)
    env.update(ROS_DOMAIN_ID=str(domain), RMW_IMPLEMENTATION='rmw_fastrtps_cpp', PYTHONUNBUFFERED='1',
               **loopback_env())
    env.update(extra)
    return env


class NodeProcess:
    """A node (or any command) in a subprocess; output kept in a file for failure messages."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self._dir = tempfile.TemporaryDirectory(prefix='clover-node-')
        self.log_path = Path(self._dir.name) / 'output.txt'
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL)

    @classmethod
    def python(cls, module: str, *args: str, env: dict[str, str]) -> 'NodeProcess':
        return cls([sys.executable, '-m', module, *args], env)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send `sig`, wait; SIGKILL after `timeout`. Returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def __enter__(self) -> 'NodeProcess':
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


class RosClient(OperatorClient):
    """The operator CLI's client node, in a given domain, with the test suite's default waits."""

    def __init__(self, domain: int, name: str = 'test_client', namespace: str = 'clover') -> None:
        super().__init__(namespace, name, domain_id=domain)

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0):
        """Call a service, waiting up to `timeout` for it to appear and again for the answer
        (ping, the one idempotent service, is resent once after a timeout)."""
        return super().call(srv_type, name, request, timeout=timeout, wait=timeout,
                            retries=1 if name.rsplit('/', 1)[-1] == 'ping' else 0)


CLI = [sys.executable, '-m', 'clover_bringup.cli']


def clover(domain: int, *args: str, timeout: float = 90.0) -> subprocess.CompletedProcess:
    """Run one `clover` command in `domain`; its CompletedProcess (text output)."""
    return subprocess.run([*CLI, *args], env=ros_env(domain), capture_output=True, text=True,
                          timeout=timeout)


def clover_here(*args: str, domain: int | None = None) -> subprocess.CompletedProcess:
    """Run one `clover` command in this process (clover_bringup.cli.main): its exit status and
    output as `clover()` gives them, without a new interpreter that imports rclpy (~2 s of CPU
    each). For commands whose process is not what the test is about: offline files, argument
    errors, --help, and (with `domain`) commands that talk to the stack in that ROS domain
    (param, echo, hz, node list, status, arm, wind, jump, ...). Each such command opens its own
    rclpy context and participant, as in its own process (ros_client.OperatorClient), and reads
    the domain from ROS_DOMAIN_ID: set here for the call and restored after it. Output that
    rclpy's own logger writes to the file descriptor is not captured (the CLI prints its
    results and errors through sys.stdout and sys.stderr)."""
    if domain is None:
        return run_captured(clover_main, args)
    previous = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    try:
        return run_captured(clover_main, args)
    finally:
        if previous is None:
            os.environ.pop('ROS_DOMAIN_ID', None)
        else:
            os.environ['ROS_DOMAIN_ID'] = previous


def start_driver(port: str, domain: int, *params: str) -> NodeProcess:
    """`python -m clover_driver.node` on `port` with `-p name:=value` parameters."""
    args = ['--ros-args', '-p', f'port:={port}']
    for p in params:
        args += ['-p', p]
    return NodeProcess.python('clover_driver.node', *args, env=ros_env(domain))


def diag_values(msgs: list) -> dict:
    """Key-values of the newest driver DiagnosticStatus, plus '_level' and '_message'."""
    for arr in reversed(msgs):
        for st in arr.status:
            if st.name.endswith('driver'):
                return {kv.key: kv.value for kv in st.values} | {'_level': st.level[0], '_message': st.message}
    return {}


def wait_until(pred: Callable[[], bool], timeout: float, what: str, step: float = 0.02) -> None:
    """Poll `pred` until true; AssertionError naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(step)
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')


def check_capture_on_imu(raw: list, events: list) -> dict:
    """The jump capture as imu/data_raw carries it (docs/driver.md): between the robot's
    capture_start and capture_end events only capture samples (no gyro, no orientation:
    covariance[0] -1; the capture mode's accel covariance), at the chip's 500 Hz, each once,
    stamped increasing; some above the fusion mode's 4 g and below the 16 g clip. Fusion samples
    (a gyro covariance) before and after. Returns what it measured."""
    from clover_msgs_py.contract.convert import ns_from_time
    from clover_msgs_py.protocol.scaling import CAPTURE_ACCEL_NOISE, CAPTURE_RATE_HZ, STANDARD_GRAVITY

    t0 = next(ns_from_time(e.header.stamp) for e in events if e.source == 'capture_start')
    t1 = next(ns_from_time(e.header.stamp) for e in events if e.source == 'capture_end')
    stamped = [(ns_from_time(m.header.stamp), m) for m in raw]
    inside = [m for t, m in stamped if t0 <= t < t1]
    outside = [m for t, m in stamped if not t0 <= t < t1]
    assert inside and all(m.angular_velocity_covariance[0] == -1.0 and m.orientation_covariance[0] == -1.0
                          for m in inside)
    assert all(m.linear_acceleration_covariance[0] == pytest.approx(CAPTURE_ACCEL_NOISE ** 2) for m in inside)
    assert outside and all(m.angular_velocity_covariance[0] > 0 for m in outside)   # fusion around it
    t = [ns_from_time(m.header.stamp) for m in inside]
    d = [b - a for a, b in zip(t, t[1:])]
    period = 1e9 / CAPTURE_RATE_HZ
    small = [(i, round(x / 1e6, 3)) for i, x in enumerate(d) if x <= 0.7 * period]
    assert not small, f'intervals (ms) under 0.7 period at (index, ms): {small[:10]} of {len(d)}; ' \
                      f'around the first: {[round(x / 1e6, 3) for x in d[max(0, small[0][0] - 5):small[0][0] + 6]]}'
    # the chip's 500 Hz: its clock within +-1 % (imu_synth.CLOCK_TOLERANCE), the driver's stamps
    # slewing into a new clock fit by up to clock.MAX_SLEW more; the median interval, since the
    # mean over a sample not published (up to 3 %, below) counts its gap as one interval
    from clover_driver.clock import MAX_SLEW
    assert statistics.median(d) == pytest.approx(period, rel=0.01 + MAX_SLEW), \
        f'median interval {statistics.median(d) / 1e6:.4f} ms, mean {sum(d) / len(d) / 1e6:.4f} ms, {len(d)} intervals'
    assert len(inside) >= 0.97 * (t[-1] - t[0]) / period, \
        (f'{len(inside)} capture samples over {(t[-1] - t[0]) / 1e6:.1f} ms; intervals over 1.5 periods '
         f'(ms): {[round(x / 1e6, 2) for x in d if x > 1.5 * period][:20]}')   # at most 3 % not published
    peak = [max(abs(m.linear_acceleration.x), abs(m.linear_acceleration.y), abs(m.linear_acceleration.z))
            for m in inside]
    g = STANDARD_GRAVITY
    assert any(4 * g < p < 15.9 * g for p in peak), max(peak) / g   # unclipped beyond the fusion 4 g
    before = [ns_from_time(m.header.stamp) for m in outside if ns_from_time(m.header.stamp) < t0]
    after = [ns_from_time(m.header.stamp) for m in outside if ns_from_time(m.header.stamp) >= t1]
    return {'samples': len(inside), 'rate_hz': 1e9 / (sum(d) / len(d)),
            'gap_in_ms': (t0 - before[-1]) / 1e6 if before else None,
            'gap_out_ms': (after[0] - t[-1]) / 1e6 if after else None, 'peak_g': max(peak) / g}
