"""A TCP client link (to a Senso Data Provider, by default 127.0.0.1:53450)."""

from __future__ import annotations

import select
import socket
import time

from glove_io.errors import TransportLost
from glove_io.transports.base import Transport

_READ_CHUNK = 65536


class TcpTransport(Transport):
    def __init__(self, host: str, port: int, connect_timeout: float = 2.0) -> None:
        self.host = host
        self.port = port
        self.connect_timeout = connect_timeout
        self.description = f"tcp {host}:{port}"
        self._sock: socket.socket | None = None

    @property
    def is_open(self) -> bool:
        return self._sock is not None

    def open(self) -> None:
        sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self._sock = sock

    def read(self, timeout: float) -> bytes:
        sock = self._require()
        try:
            ready, _, _ = select.select([sock], [], [], max(0.0, timeout))
            if not ready:
                return b""
            data = sock.recv(_READ_CHUNK)
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise TransportLost(f"{self.description}: {exc}") from exc
        if not data:
            raise TransportLost(f"{self.description}: connection closed by the provider")
        return data

    def write(self, data: bytes, timeout: float = 1.0) -> None:
        sock = self._require()
        view = memoryview(data)
        deadline = time.monotonic() + timeout
        while view:  # the socket stays non-blocking: a reader thread may be in select() on it
            try:
                view = view[sock.send(view):]
            except BlockingIOError:
                pass
            except OSError as exc:
                raise TransportLost(f"{self.description}: {exc}") from exc
            if view:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([], [sock], [], remaining)[1]:
                    raise TransportLost(f"{self.description}: write timed out (provider not reading)")

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()

    def _require(self) -> socket.socket:
        if self._sock is None:
            raise TransportLost(f"{self.description}: not open")
        return self._sock
