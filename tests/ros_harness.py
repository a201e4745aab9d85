"""Shared helpers for tests that run real ROS nodes: an in-process client and node processes.

`ros_domain()` gives each test its own ROS_DOMAIN_ID (derived from the run's), so a node left
over from one test can never answer another. `RosClient` is an rclpy node in its own Context,
spun on a background thread. `NodeProcess` runs a node as a subprocess with its output in a file
and stops it with SIGINT (then SIGKILL) so that a failing test never leaves it running.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

_domains = itertools.count()


def ros_domain() -> int:
    """A ROS_DOMAIN_ID for one test: 1..100, different from the previous 99 tests' of this run."""
    base = int(os.environ.get('ROS_DOMAIN_ID', '1'))
    return (base + next(_domains)) % 100 + 1


def ros_env(domain: int, **extra: str) -> dict[str, str]:
    """Environment for a node process in `domain`, loopback discovery."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               RMW_IMPLEMENTATION='rmw_fastrtps_cpp', PYTHONUNBUFFERED='1')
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


class RosClient:
    """An in-process rclpy node in its own Context and domain, spun on a background thread."""

    def __init__(self, domain: int, name: str = 'test_client', namespace: str = 'clover') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, namespace=namespace, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:   # noqa: BLE001 - shutting down under the spinner
                if not self.context.ok():
                    return
                raise

    def collect(self, msg_type, topic: str, qos) -> list:
        """Subscribe and return the list that received messages are appended to."""
        got: list = []
        self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0):
        """Call a service (waiting for it to appear); the response, or TimeoutError."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f'service {name} did not appear')
            future = client.call_async(request if request is not None else srv_type.Request())
            deadline = time.monotonic() + timeout
            while not future.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(f'service {name} did not answer')
                time.sleep(0.005)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.context.try_shutdown()
        self._thread.join(timeout=5)
        self.node.destroy_node()

    def __enter__(self) -> 'RosClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def wait_until(pred: Callable[[], bool], timeout: float, what: str, step: float = 0.02) -> None:
    """Poll `pred` until true; AssertionError naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(step)
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
