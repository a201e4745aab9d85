"""ChildProxy, the request/response proxy of the driver's link process and the sim's serving
process, against a small child written here: messages in order (batches handed out one by one),
a Call's value or its typed error, no reply as None, and a dead child failing the waiting call
at once with the `gone` error instead of leaving it to its timeout."""
import os
import sys
import textwrap
import threading
import time

import pytest

from clover_msgs_py.child_process import ChildProxy, discard_prespawned, portable, prespawn, run_forked, take_or_spawn
from clover_msgs_py.errors import InputError, OperationError

pytestmark = pytest.mark.fast

CHILD = textwrap.dedent('''
    import os, sys
    from clover_msgs_py.child_process import Call, LockedSender, Reply, Stopped, child_connection
    from clover_msgs_py.errors import OperationError
    from clover_msgs_py.child_process import first_message
    conn = child_connection(int(sys.argv[1]))
    send = LockedSender(conn)
    first = first_message(conn)                   # EOF before it (a discarded prespawned child): exit 0
    send(['hello', first, os.getpid()])                        # a batch: two messages, one pipe write
    while True:
        req = conn.recv()
        if req == 'stop':
            send(Stopped())
            break
        if req == 'die':
            os._exit(3)
        if type(req) is Call:
            if req.request == 'fail':
                send(Reply(req.token, error=OperationError('refused here')))
            elif req.request == 'silent':
                send('silent seen')                   # and no Reply
            else:
                send(Reply(req.token, req.request * 2))
''')


class Gone(OperationError):
    """The test's `gone` error."""


@pytest.fixture
def child_module(tmp_path, monkeypatch):
    (tmp_path / 'proxy_test_child.py').write_text(CHILD)
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join([str(tmp_path), *sys.path]))
    yield 'proxy_test_child'
    discard_prespawned()


@pytest.fixture
def proxy(child_module):
    got, ended, silent = [], threading.Event(), threading.Event()

    def on_message(msg):
        got.append(msg)
        if msg == 'silent seen':
            silent.set()
    p = ChildProxy('proxy_test_child', on_message, lambda reason: Gone(reason), 'test', on_end=ended.set)
    p.got, p.ended_cb, p.silent = got, ended, silent
    p.start('config')
    yield p
    p.stop('stop', timeout=5.0)


def test_messages_in_order_values_and_typed_errors(proxy):
    assert proxy.call(21, timeout=10.0).get() == 42      # the first reply: the child is up
    assert proxy.got[:2] == ['hello', 'config']           # the batch, one message at a time
    reply = proxy.call('fail', timeout=10.0)
    with pytest.raises(OperationError, match='refused here'):
        reply.get()                                       # the child's own class, not rebuilt from a name
    t0 = time.monotonic()
    assert proxy.call('silent', timeout=0.3) is None      # no reply: None after the timeout
    assert 0.3 <= time.monotonic() - t0 < 5.0
    proxy.stop('stop')
    assert proxy.ended.is_set() and proxy.ended_cb.is_set()
    assert proxy.got[:2] + proxy.got[3:] == ['hello', 'config', 'silent seen']  # Stopped is the proxy's, not on_message's
    after = proxy.call(1, timeout=10.0)                   # a stopped child: the gone error, at once
    assert isinstance(after.error, Gone)


def test_a_dead_child_fails_the_waiting_call_at_once(proxy):
    assert proxy.call(1, timeout=10.0).get() == 2
    result = []
    caller = threading.Thread(target=lambda: result.append(proxy.call('silent', timeout=60.0)))
    caller.start()
    assert proxy.silent.wait(10.0)                        # the child has the call and stays silent
    t0 = time.monotonic()
    proxy.send('die')
    caller.join(30.0)
    # far less than the call's 60 s: the receiver sees EOF and fails the call (process exit on a loaded machine: s)
    assert not caller.is_alive() and time.monotonic() - t0 < 30.0
    assert isinstance(result[0].error, Gone) and proxy.ended_cb.is_set()


class Wide(InputError):
    def __init__(self, a: int, b: int) -> None:
        super().__init__(f'{a} and {b}')


def test_portable_keeps_a_plain_error_and_rebuilds_an_unpicklable_one_of_its_kind():
    plain = OperationError('x')
    assert portable(plain) is plain
    wide = portable(Wide(1, 2))
    assert type(wide) is InputError and str(wide) == 'Wide: 1 and 2'


def test_a_prespawned_child_is_the_one_the_proxy_starts_with(child_module):
    early, = prespawn(child_module)
    got, hello = [], threading.Event()

    def on_message(msg):
        got.append(msg)
        hello.set()
    p = ChildProxy(child_module, on_message, lambda reason: Gone(reason), 'test')
    p.start('config')
    try:
        assert p.call(2, timeout=10.0).get() == 4
        assert got[:2] == ['hello', 'config'] and got[2] == early.pid    # the prespawned process answers
    finally:
        p.stop('stop', timeout=5.0)


def test_a_prespawned_child_nobody_takes_exits_0_when_discarded(child_module):
    prespawn(child_module)
    proc, conn = take_or_spawn(child_module)      # taken: not discarded
    conn.close()                                  # what discard_prespawned does: EOF before the configuration
    assert proc.wait(timeout=30.0) == 0           # its first_message exits 0 (process start on a loaded machine: s)
    prespawn(child_module)
    discard_prespawned()                          # waits for it, killed after EXIT_WAIT at most


def test_run_forked_returns_the_copys_result_and_keeps_its_imports_out_of_this_process():
    """The value comes back by pickle; a module the copy imports is not imported here; a
    CloverError comes back as itself, any other error as an OperationError."""
    import sys as _sys

    def work():
        import json.tool            # noqa: F401 - only the copy imports it
        return os.getpid(), 'json.tool' in _sys.modules, [1.5, 2.5]
    assert 'json.tool' not in sys.modules
    pid, imported_there, values = run_forked(work)
    assert pid != os.getpid() and imported_there and values == [1.5, 2.5]
    assert 'json.tool' not in sys.modules

    def refuse():
        raise InputError('bad parameter')
    with pytest.raises(InputError, match='bad parameter'):
        run_forked(refuse)

    def crash():
        raise ZeroDivisionError('boom')
    with pytest.raises(OperationError, match='ZeroDivisionError: boom'):
        run_forked(crash)
