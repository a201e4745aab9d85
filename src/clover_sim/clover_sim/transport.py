"""Where the virtual robot is reachable: a raw pty pair (with a stable symlink) or TCP on 127.0.0.1."""
from __future__ import annotations

import errno
import os
import socket
import tty
from pathlib import Path

from .errors import TransportError

TX_BUFFER_MAX = 64 * 1024     # bytes held when the peer does not read; beyond: tx overflow


class Transport:
    """Non-blocking byte link to one PC peer; subclasses implement the OS side."""

    def __init__(self) -> None:
        self._tx = bytearray()
        self.tx_overflow_bytes = 0
        self.tx_overflows = 0

    def write(self, data: bytes) -> None:
        """Queue bytes and push what the OS takes; drop (and count) beyond TX_BUFFER_MAX."""
        self._tx += data
        if len(self._tx) > TX_BUFFER_MAX:
            excess = len(self._tx) - TX_BUFFER_MAX
            del self._tx[:excess]
            self.tx_overflow_bytes += excess
            self.tx_overflows += 1
        self.flush()

    def flush(self) -> None:
        while self._tx:
            n = self._send(bytes(self._tx))
            if n <= 0:
                return
            del self._tx[:n]

    def discard(self) -> None:
        self._tx.clear()


class PtyTransport(Transport):
    """A pty pair: the PC opens the slave (or the --link symlink to it); we hold the master."""

    def __init__(self, link: str | None = None) -> None:
        super().__init__()
        self.link = Path(link) if link else None
        self.master = self.slave = -1
        self.device = ''
        self.open()

    @property
    def path(self) -> str:
        """The path a client should open: the stable link if given, else the pty slave."""
        return str(self.link) if self.link else self.device

    def open(self) -> None:
        """New pty pair, raw mode, non-blocking master; (re)point the symlink atomically."""
        try:
            self.master, self.slave = os.openpty()
            tty.setraw(self.slave)
            os.set_blocking(self.master, False)
            self.device = os.ttyname(self.slave)
            if self.link:
                tmp = self.link.with_name(self.link.name + '.tmp')
                if tmp.is_symlink() or tmp.exists():
                    tmp.unlink()
                os.symlink(self.device, tmp)
                os.replace(tmp, self.link)
        except OSError as exc:
            raise TransportError(f'cannot set up the pty{" link " + str(self.link) if self.link else ""}: '
                                 f'{exc.strerror or exc}') from None

    def close(self) -> None:
        """Close both ends: a client's reads then fail like a dropped rfcomm link."""
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1
        self.discard()

    def drop(self) -> None:
        """Link drop: remove the symlink, then close the pair. A symlink left to the closed
        /dev/pts/N would let a reopening client reach whatever pty the kernel gives N to next
        (another robot's, in another test or run); without it the client's reopen fails until ours."""
        self.remove_link()
        self.close()

    def reopen(self) -> None:
        self.open()

    def remove_link(self) -> None:
        if self.link and self.link.is_symlink() and os.readlink(self.link) == self.device:
            self.link.unlink()

    def fileno(self) -> int:
        return self.master

    def read(self) -> bytes:
        if self.master < 0:
            return b''
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return b''
        except OSError as exc:
            if exc.errno == errno.EIO:
                return b''
            raise

    def _send(self, data: bytes) -> int:
        if self.master < 0:
            self._tx.clear()
            return 0
        try:
            return os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError as exc:
            if exc.errno == errno.EIO:
                return 0
            raise


class SocketTransport(Transport):
    """A TCP server on 127.0.0.1 (pyserial socket://127.0.0.1:PORT); one client at a time."""

    def __init__(self, port: int = 0) -> None:
        super().__init__()
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._server.bind(('127.0.0.1', port))
        except OSError as exc:
            raise TransportError(f'cannot listen on 127.0.0.1:{port}: {exc.strerror or exc}') from None
        self._server.listen(1)
        self._server.setblocking(False)
        self.port = self._server.getsockname()[1]
        self._client: socket.socket | None = None
        self._down = False

    @property
    def path(self) -> str:
        return f'socket://127.0.0.1:{self.port}'

    def fileno(self) -> int:
        return self._client.fileno() if self._client else self._server.fileno()

    def _accept(self) -> None:
        if self._client is None and not self._down:
            try:
                self._client, _ = self._server.accept()
                self._client.setblocking(False)
                self._client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.discard()
            except (BlockingIOError, InterruptedError):
                pass

    def read(self) -> bytes:
        self._accept()
        if self._client is None:
            return b''
        try:
            data = self._client.recv(4096)
        except (BlockingIOError, InterruptedError):
            return b''
        except OSError:
            data = b''
        if not data:
            self._client.close()
            self._client = None
        return data

    def _send(self, data: bytes) -> int:
        if self._client is None:
            self._tx.clear()
            return 0
        try:
            return self._client.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            self._client.close()
            self._client = None
            return 0

    def drop(self) -> None:
        if self._client:
            self._client.close()
            self._client = None
        self._down = True
        self.discard()

    def reopen(self) -> None:
        self._down = False

    def close(self) -> None:
        self.drop()
        self._server.close()

    def remove_link(self) -> None:
        pass
