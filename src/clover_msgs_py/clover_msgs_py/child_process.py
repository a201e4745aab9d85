"""A helper process the node owns, talking over a socket pair (the driver's link, the virtual
robot's serving loop): the node side spawns it and talks to it through a `ChildProxy`, the child
side sets itself up with `child_connection`.

A plain interpreter (`python -m MODULE FD`), not multiprocessing's spawn, which would re-import
the node and rclpy. The child ignores SIGINT/SIGTERM (the node stops it: a request, the pipe's
EOF, or the node's death through PR_SET_PDEATHSIG), so a Ctrl-C of the node's process group
cannot cut it off before it has stopped the robot's reel.

What crosses the pipe is pickled dataclasses (multiprocessing's Connection framing): each pair of
processes has one module owning its messages (clover_driver.link_messages,
clover_sim.serve_process); the request/response part is common and here: a `Call` with a token
gets one `Reply` with that token, carrying a value or a typed exception (a CloverError, pickled
as itself: never rebuilt from a class name); `Stopped` is the child's last message. The child may
post lists of messages (one pipe write for a batch): the proxy hands them out one by one, in order.
Both children lock their memory (clover_msgs_py.sched.lock_memory: mlockall of the current and
future pages, as they are touched). Before MCL_ONFAULT every page they mapped was made resident:
glibc's malloc arena per thread (64 MiB reserved each) and OpenBLAS's buffer per core, which numpy
allocates at import, were most of the serving process's 370 MiB and the link process's 185 MiB
(bench/resources.py, 2026-12-22). The children run with one malloc arena and one BLAS thread
(CHILD_ENV; their threads hold the GIL to allocate anyway, and their arrays are a few samples long).
`prespawn` starts a child before its node exists, so that its imports overlap the node's.
"""
from __future__ import annotations

import ctypes
import itertools
import logging
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Callable

from .errors import CloverError, InputError, OperationError

PR_SET_PDEATHSIG = 1
STOP_WAIT = 5.0             # s for the child's Stopped after a stop request (it may stop a reel first)
EXIT_WAIT = 3.0             # s for the process to exit after that, then it is killed

log = logging.getLogger(__name__)
# set for the children unless the environment already sets them (module docstring)
CHILD_ENV = {'MALLOC_ARENA_MAX': '1', 'OPENBLAS_NUM_THREADS': '1'}


def child_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a helper process: `base` (default os.environ) with CHILD_ENV's
    defaults for what it does not set."""
    base = dict(os.environ if base is None else base)
    return {**CHILD_ENV, **base}


def spawn(module: str) -> tuple[subprocess.Popen, Connection]:
    """Start `python -m module FD` with the other end of a socket pair; (process, our end)."""
    mine, theirs = socket.socketpair()
    proc = subprocess.Popen([sys.executable, '-m', module, str(theirs.fileno())],
                            pass_fds=[theirs.fileno()], stdin=subprocess.DEVNULL, env=child_env())
    theirs.close()
    return proc, Connection(mine.detach())


# children started ahead of their ChildProxy (prespawn): module -> (process, our end)
_early: dict[str, tuple[subprocess.Popen, Connection]] = {}
_early_lock = threading.Lock()


def prespawn(*modules: str) -> list[subprocess.Popen]:
    """Start these children now, before their ChildProxy exists: each imports its code while it
    waits for its configuration (its first message), in parallel with this process's own imports
    and node constructions; the next ChildProxy(module).start() takes it. `clover up`'s composed
    process does this first thing (clover_bringup.composed): the virtual robot's serving process
    imported for ~1.2-1.9 s (scipy.signal, the model; 0.24 s of CPU since clover_model.biquad),
    which was on the path to ready after the node process's own imports."""
    with _early_lock:
        for module in modules:
            if module not in _early:
                _early[module] = spawn(module)
        return [_early[module][0] for module in modules]


def discard_prespawned() -> None:
    """Stop the prespawned children no ChildProxy took: close our end (the child sees EOF before
    its configuration and exits 0) and wait for them (killed after EXIT_WAIT)."""
    with _early_lock:
        left = list(_early.values())
        _early.clear()
    for proc, conn in left:
        conn.close()
        try:
            proc.wait(timeout=EXIT_WAIT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def take_or_spawn(module: str) -> tuple[subprocess.Popen, Connection]:
    """The prespawned child of `module` if there is one (and it is alive), else a new one."""
    with _early_lock:
        early = _early.pop(module, None)
    if early is not None:
        if early[0].poll() is None:
            return early
        early[1].close()
    return spawn(module)


def first_message(conn: Connection):
    """The child's configuration, its first message; exit 0 if the node closed its end before
    sending one (a prespawned child nobody took: discard_prespawned)."""
    try:
        return conn.recv()
    except (EOFError, OSError):
        sys.exit(0)


def child_connection(fd: int) -> Connection:
    """The child's end, after ignoring SIGINT/SIGTERM and asking to die with its parent."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    return Connection(fd)


class LockedSender:
    """`send(item)` on a Connection from several threads; a closed peer is not an error here
    (the other side is gone: its reader reports that)."""

    def __init__(self, conn: Connection) -> None:
        self._conn = conn
        self._lock = threading.Lock()

    def __call__(self, item) -> None:
        with self._lock:
            try:
                self._conn.send(item)
            except (OSError, EOFError, BrokenPipeError, ValueError):   # ValueError: closed here
                pass


# ---- the request/response part of every child's messages --------------------------------

@dataclass(frozen=True)
class Call:
    """Parent -> child: `request` (the pair's own message type), answered by one Reply(token)."""
    token: int
    request: object


@dataclass(frozen=True)
class Reply:
    """Child -> parent: the answer to Call(token): `value`, or `error`, raised in the caller."""
    token: int
    value: object = None
    error: CloverError | None = None

    def get(self):
        """The value, or the error raised."""
        if self.error is not None:
            raise self.error
        return self.value


@dataclass(frozen=True)
class Stopped:
    """Child -> parent, the last message: the child has stopped."""


def portable(error: CloverError) -> CloverError:
    """`error` itself when it survives pickling (the usual one-message CloverError), else an
    error of its kind (InputError / OperationError) with its message: an exception whose
    constructor takes other arguments cannot be rebuilt on the other side."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:   # noqa: BLE001 - any failure to rebuild it
        kind = InputError if isinstance(error, InputError) else OperationError
        return kind(f'{type(error).__name__}: {error}')


def run_forked(fn: Callable[[], object]) -> object:
    """fn() in a forked copy of this process; its result (or its CloverError) pickled back.

    What fn imports and allocates goes with the copy: the virtual robot's serving process builds
    its jump profile this way (the model's ODE solve imports scipy.integrate, ~0.6 s and ~50 MiB
    it would otherwise hold, untouched, for the rest of the run). For a single-threaded caller
    (fork copies only the calling thread), before it locks its memory. The copy dies with its
    parent (PR_SET_PDEATHSIG); an error that is not a CloverError comes back as an OperationError."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                                    # the copy: compute, write, leave
        os.close(r)
        try:
            try:
                ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
            except (OSError, AttributeError):
                pass
            try:
                data = pickle.dumps((True, fn()))
            except CloverError as exc:
                data = pickle.dumps((False, portable(exc)))
            except BaseException as exc:            # noqa: BLE001 - reported to the parent
                data = pickle.dumps((False, OperationError(f'{type(exc).__name__}: {exc}')))
            with os.fdopen(w, 'wb') as f:
                f.write(data)
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, 'rb') as f:
        data = f.read()
    os.waitpid(pid, 0)
    if not data:
        raise OperationError('the forked helper died before it returned its result')
    ok, value = pickle.loads(data)
    if not ok:
        raise value
    return value


class ChildProxy:
    """The node's side of a helper process: spawn, a receiver thread that hands every message to
    `on_message` (in order, Reply and Stopped excepted), `call()` for requests with an answer,
    `send()` for one-way ones, `stop()`. `gone(reason)` makes the error that calls still waiting
    get when the child stops or dies (the driver's LinkDown, the sim's SimProcessError);
    `on_end()` is called on the receiver thread when the child has said Stopped or its end closed."""

    def __init__(self, module: str, on_message: Callable[[object], None],
                 gone: Callable[[str], CloverError], name: str,
                 on_end: Callable[[], None] | None = None) -> None:
        self.module = module
        self._on_message = on_message
        self._on_end = on_end
        self._gone = gone
        self._name = name
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None
        self._send: LockedSender | None = None
        self._tokens = itertools.count(1)
        self._waiting: dict[int, list] = {}     # token -> [Event, Reply | None]
        self._lock = threading.Lock()
        self._receiver: threading.Thread | None = None
        self.ended = threading.Event()          # the child said Stopped, or its end closed
        self.handler_errors = 0                 # exceptions raised by on_message (logged)

    def start(self, first: object) -> None:
        """Spawn the child, send it `first` (its configuration), start receiving."""
        self._proc, self._conn = take_or_spawn(self.module)
        self._send = LockedSender(self._conn)
        self._send(first)
        self._receiver = threading.Thread(target=self._receive, name=f'{self._name}-receiver', daemon=True)
        self._receiver.start()

    def send(self, item: object) -> None:
        """A one-way message to the child (a closed child: dropped, its end is reported)."""
        if self._send is not None:
            self._send(item)

    def call(self, request: object, timeout: float) -> Reply | None:
        """Send Call(token, request); the child's Reply, or None when none came in `timeout` s."""
        token = next(self._tokens)
        slot = [threading.Event(), None]
        with self._lock:
            self._waiting[token] = slot
        if self.ended.is_set():
            slot[1] = Reply(token, error=self._gone('the process has stopped'))
        else:
            self.send(Call(token, request))
            slot[0].wait(timeout)
        with self._lock:
            self._waiting.pop(token, None)
        return slot[1]

    def stop(self, request: object, timeout: float = STOP_WAIT) -> None:
        """Send `request` (the child's stop message), wait for its Stopped and its exit (killed
        after EXIT_WAIT), close our end; on_message is not called any more when this returns."""
        self.send(request)
        self.ended.wait(timeout)
        if self._receiver is not None:
            self._receiver.join(timeout=2.0)
        if self._proc is not None:
            try:
                self._proc.wait(timeout=EXIT_WAIT)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        if self._conn is not None:
            self._conn.close()
        self._fail_waiting('stopped')

    def _receive(self) -> None:
        conn = self._conn
        try:
            while True:
                try:
                    item = conn.recv()      # type: ignore[union-attr]
                except (EOFError, OSError):
                    return
                except Exception:   # noqa: BLE001 - a message this side cannot unpickle: a bug
                    log.exception('unreadable message from %s: receiver stopped', self.module)
                    return
                for msg in item if type(item) is list else (item,):
                    if type(msg) is Reply:
                        with self._lock:
                            slot = self._waiting.get(msg.token)
                        if slot is not None:
                            slot[1] = msg
                            slot[0].set()
                    elif type(msg) is Stopped:
                        return
                    else:
                        try:
                            self._on_message(msg)
                        except Exception:   # noqa: BLE001 - a handler bug must not kill the receiver
                            self.handler_errors += 1
                            log.exception('error while handling %s from %s', type(msg).__name__, self.module)
        finally:
            self.ended.set()
            self._fail_waiting('the process has stopped')
            if self._on_end is not None:
                self._on_end()

    def _fail_waiting(self, reason: str) -> None:
        with self._lock:
            slots = [(token, slot) for token, slot in self._waiting.items() if not slot[0].is_set()]
        for token, slot in slots:
            slot[1] = Reply(token, error=self._gone(reason))
            slot[0].set()
