"""``tcpin:HOST:PORT``: a TCP server the autopilot (or a router such as mavlink-router) dials.

The first connection is the link; later ones are closed at once (one autopilot per link, as a
second TCP peer would be a second source of truth). When that connection ends the link is lost,
as with the TCP client: the watchdog and the flight decide what happens next.
"""

from __future__ import annotations

import asyncio
import contextlib

from companion.adapters.transports import Receiver
from companion.errors import LinkError


class _ServerProtocol(asyncio.Protocol):
    def __init__(self, owner: TcpServerTransport) -> None:
        self._owner = owner
        self._tcp: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        if not self._owner.adopt(transport):
            transport.close()
            return
        self._tcp = transport

    def data_received(self, data: bytes) -> None:
        if self._tcp is not None:
            self._owner.data_received(data)

    def eof_received(self) -> bool | None:
        return None

    def connection_lost(self, exc: Exception | None) -> None:
        if self._tcp is not None:
            self._owner.connection_lost(exc)


class TcpServerTransport:
    """Listen on HOST:PORT; the first TCP peer is the link (``local_address``: the bound one)."""

    datagram = False

    def __init__(self, host: str, port: int) -> None:
        self.host = host
        self.port = port
        self._server: asyncio.Server | None = None
        self._tcp: asyncio.Transport | None = None
        self._receiver: Receiver | None = None
        self._had_peer = False

    @property
    def name(self) -> str:
        return f"tcpin:{self.host}:{self.port}"

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._server is None or not self._server.sockets:
            return None
        host, port = self._server.sockets[0].getsockname()[:2]
        return (str(host), int(port))

    async def open(self, receiver: Receiver) -> None:
        loop = asyncio.get_running_loop()
        self._receiver = receiver
        self._had_peer = False
        try:
            self._server = await loop.create_server(
                lambda: _ServerProtocol(self), self.host, self.port
            )
        except OSError as exc:
            raise LinkError(f"cannot open {self.name}: {exc}") from exc

    def adopt(self, transport: asyncio.Transport) -> bool:
        """Take a new connection if it is the first since ``open``."""
        if self._had_peer or self._receiver is None:
            return False
        self._had_peer = True
        self._tcp = transport
        return True

    def data_received(self, data: bytes) -> None:
        if self._receiver is not None:
            self._receiver.on_bytes(data, None)

    def connection_lost(self, exc: Exception | None) -> None:
        self._tcp = None
        receiver, self._receiver = self._receiver, None
        if receiver is not None:
            receiver.on_lost("tcp peer closed" if exc is None else f"tcp peer lost: {exc}")

    def send(self, packet: bytes) -> str | None:
        tcp = self._tcp
        if tcp is None or tcp.is_closing():
            return "send_no_peer" if self._receiver is not None else "send_closed"
        tcp.write(packet)
        return None

    async def aclose(self) -> None:
        self._receiver = None
        tcp, self._tcp = self._tcp, None
        server, self._server = self._server, None
        if tcp is not None:
            tcp.close()
        if server is not None:
            server.close()
            with contextlib.suppress(OSError):
                await server.wait_closed()
