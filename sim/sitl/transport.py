"""Byte transports the SITL listens on: ``tcpin:HOST:PORT``, ``udpin:HOST:PORT``, ``udpout:HOST:PORT``.

Non-blocking sockets polled by the autopilot loop. A TCP server takes one client at a time;
a new connection replaces the old one (a client that reconnects after a crash is served at
once, like ArduPilot's SITL serial port). Port 0 picks a free port; ``connect_url`` is what
a client passes to pymavlink or the vehicle link.
"""
from __future__ import annotations

import errno
import select
import socket
from typing import Any, Sequence

from common.errors import InputError

MAX_PENDING_BYTES = 1 << 20   # a client that stops reading loses telemetry, like a full serial buffer


def parse_listen_url(url: str) -> tuple[str, str, int]:
    scheme, _, rest = url.partition(":")
    host, _, port_text = rest.rpartition(":")
    if scheme not in ("tcpin", "udpin", "udpout") or not host or not port_text.isdigit():
        raise InputError(f"expected tcpin:HOST:PORT, udpin:HOST:PORT or udpout:HOST:PORT, got {url!r}",
                         field="listen")
    port = int(port_text)
    if port > 65535 or (scheme == "udpout" and port == 0):
        raise InputError(f"bad port in {url!r}", field="listen")
    return scheme, host, port


class Transport:
    """One endpoint: ``recv()`` returns what arrived (b'' if nothing), ``send()`` never blocks."""

    connect_url: str

    @property
    def connected(self) -> bool:
        """A client is there to talk to (TCP: accepted; UDP: a peer address is known)."""
        return False

    def fileno(self) -> int: ...
    def recv(self) -> bytes: ...
    def send(self, data: bytes) -> None: ...
    def close(self) -> None: ...

    def wait(self, timeout_s: float, also: Sequence[Any] = ()) -> None:
        """Sleep until data may be readable (here or on ``also``) or ``timeout_s`` passed."""
        try:
            select.select([self, *also], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            pass


def _client_host(host: str) -> str:
    return "127.0.0.1" if host in ("0.0.0.0", "") else host


class TcpServer(Transport):
    def __init__(self, host: str, port: int) -> None:
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listen.bind((host, port))
        except OSError as error:
            self._listen.close()
            raise InputError(f"cannot listen on {host}:{port}: {error.strerror}", field="listen") from None
        self._listen.listen(1)
        self._listen.setblocking(False)
        self.port = self._listen.getsockname()[1]
        self.connect_url = f"tcp:{_client_host(host)}:{self.port}"
        self._client: socket.socket | None = None
        self._pending = bytearray()

    @property
    def connected(self) -> bool:
        return self._client is not None

    def wait(self, timeout_s: float, also: Sequence[Any] = ()) -> None:
        watch = [self._listen, *also] + ([self._client] if self._client else [])
        try:
            select.select(watch, [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            pass

    def _accept(self) -> None:
        try:
            client, _ = self._listen.accept()
        except BlockingIOError:
            return
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._drop_client()
        self._client = client

    def _drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
        self._client = None
        self._pending.clear()

    def recv(self) -> bytes:
        self._accept()
        if self._client is None:
            return b""
        chunks = []
        while True:
            try:
                data = self._client.recv(65536)
            except BlockingIOError:
                break
            except OSError:
                self._drop_client()
                break
            if not data:            # orderly close by the client
                self._drop_client()
                break
            chunks.append(data)
        return b"".join(chunks)

    def send(self, data: bytes) -> None:
        if self._client is None:
            return
        if len(self._pending) + len(data) > MAX_PENDING_BYTES:
            return
        self._pending += data
        try:
            sent = self._client.send(self._pending)
        except BlockingIOError:
            return
        except OSError as error:
            if error.errno not in (errno.EAGAIN, errno.EWOULDBLOCK):
                self._drop_client()
            return
        del self._pending[:sent]

    def close(self) -> None:
        self._drop_client()
        self._listen.close()


class UdpEndpoint(Transport):
    """``udpin`` binds and answers whoever sent last; ``udpout`` sends to a fixed address."""

    def __init__(self, host: str, port: int, outbound: bool) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        if outbound:
            self._peer: tuple[str, int] | None = (host, port)
            self._sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
            self.connect_url = f"udpin:{_client_host(host)}:{port}"
        else:
            self._peer = None
            try:
                self._sock.bind((host, port))
            except OSError as error:
                self._sock.close()
                raise InputError(f"cannot listen on {host}:{port}: {error.strerror}", field="listen") from None
            self.connect_url = f"udpout:{_client_host(host)}:{self._sock.getsockname()[1]}"
        self._outbound = outbound

    @property
    def connected(self) -> bool:
        return self._peer is not None

    def fileno(self) -> int:
        return self._sock.fileno()

    def recv(self) -> bytes:
        chunks = []
        while True:
            try:
                data, address = self._sock.recvfrom(65536)
            except (BlockingIOError, ConnectionRefusedError):
                break
            except OSError:
                break
            if not self._outbound:
                self._peer = address
            chunks.append(data)
        return b"".join(chunks)

    def send(self, data: bytes) -> None:
        if self._peer is None:
            return
        try:
            self._sock.sendto(data, self._peer)
        except OSError:
            pass   # nobody listening (yet): UDP telemetry is simply lost

    def close(self) -> None:
        self._sock.close()


def open_transport(url: str) -> Transport:
    scheme, host, port = parse_listen_url(url)
    if scheme == "tcpin":
        return TcpServer(host, port)
    return UdpEndpoint(host, port, outbound=scheme == "udpout")
