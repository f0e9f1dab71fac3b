"""The byte carriers under the MAVLink link: UDP, TCP, serial and an in-memory pair.

A ``Transport`` moves bytes and nothing else: it hands every datagram or stream chunk to its
``Receiver`` (a UDP datagram with its sender's address), reports once when the other end is
gone for good (a stream closed, a device unplugged) and says why a send was dropped. What the
bytes mean, and whom to believe, is the session's business, so the link can run over any of
them, and a test can fly a whole companion over ``memory_pair()`` in one process with a fake
autopilot on the other end.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from companion.adapters.serial_port import SerialPort, termios_speed
from companion.errors import ConfigError, LinkError
from companion.protocol.source_lock import WireAddress


@dataclass(frozen=True, slots=True)
class Receiver:
    """Where a transport delivers.

    Attributes:
        on_bytes: every datagram or chunk read, with the sender's address (UDP; None on a
            transport with one peer); returns whether it held anything the vehicle said and the
            receiver believed (a listening UDP socket then replies to that sender, see
            ``UdpTransport``).
        on_lost: the other end is gone for good (called at most once per open, never on our
            own close).
        on_error: a transient error worth counting, by reason (e.g. ``socket_error``).
    """

    on_bytes: Callable[[bytes, WireAddress | None], bool]
    on_lost: Callable[[str], None]
    on_error: Callable[[str], None]


class Transport(Protocol):
    """One open-able, close-able carrier of MAVLink bytes (reopenable after ``aclose``)."""

    @property
    def name(self) -> str:
        """For messages, e.g. ``udpin:127.0.0.1:14541``."""
        ...

    @property
    def datagram(self) -> bool:
        """Whether a packet never spans two deliveries (UDP, the in-memory pair)."""
        ...

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The bound local (host, port) of a socket, None otherwise or when closed."""
        ...

    async def open(self, receiver: Receiver) -> None:
        """Start delivering to ``receiver``.

        Raises:
            LinkError: the carrier cannot be opened.
        """
        ...

    def send(self, packet: bytes) -> str | None:
        """Queue one packet; None if it went out, else the drop reason (``send_closed`` ...)."""
        ...

    async def aclose(self) -> None:
        """Stop delivering and release the carrier (idempotent)."""
        ...


# -- UDP --------------------------------------------------------------------------------------


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._owner.datagram_received(data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable while the autopilot is not up yet: expected, keep going
        self._owner.error_received()

    def connection_lost(self, exc: Exception | None) -> None:
        self._owner.socket_closed()


class UdpTransport:
    """``udpin`` (listen, reply to the vehicle) or ``udpout`` (send to a fixed address).

    A listening socket replies to the first sender whose datagram the receiver believed, and
    only to it until it is reopened: a spoofer on another port cannot divert the replies, even
    with packets the receiver would take (the session's own lock refuses those anyway).

    Args:
        host: the address to bind (listen) or send to.
        port: the port; 0 with ``listen`` binds a free one (see ``local_address``).
        listen: udpin when True, udpout when False.
    """

    datagram = True

    def __init__(self, host: str, port: int, *, listen: bool) -> None:
        self.host = host
        self.port = port
        self.listen = listen
        self._udp: asyncio.DatagramTransport | None = None
        self._receiver: Receiver | None = None
        self._peer: WireAddress | None = None
        self._closed: asyncio.Future[None] | None = None

    @property
    def name(self) -> str:
        return f"{'udpin' if self.listen else 'udpout'}:{self.host}:{self.port}"

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._udp is None:
            return None
        host, port = self._udp.get_extra_info("sockname")[:2]
        return (str(host), int(port))

    async def open(self, receiver: Receiver) -> None:
        loop = asyncio.get_running_loop()
        self._receiver = receiver
        self._peer = None
        self._closed = loop.create_future()
        try:
            if self.listen:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), local_addr=(self.host, self.port)
                )
            else:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), remote_addr=(self.host, self.port)
                )
                self._peer = (self.host, self.port)
        except OSError as exc:
            raise LinkError(f"cannot open {self.name}: {exc}") from exc
        self._udp = transport

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        receiver = self._receiver
        source = (str(addr[0]), int(addr[1]))
        if receiver is not None and receiver.on_bytes(data, source) and self._peer is None:
            self._peer = source

    def socket_closed(self) -> None:
        if self._closed is not None and not self._closed.done():
            self._closed.set_result(None)

    def error_received(self) -> None:
        if self._receiver is not None:
            self._receiver.on_error("socket_error")

    def send(self, packet: bytes) -> str | None:
        udp = self._udp
        if udp is None or udp.is_closing():
            return "send_closed"
        if self._peer is None:
            return "send_no_peer"  # udpin: the vehicle has not spoken yet
        if self.listen:
            udp.sendto(packet, self._peer)
        else:
            udp.sendto(packet)
        return None

    async def aclose(self) -> None:
        udp, self._udp = self._udp, None
        self._receiver = None
        if udp is not None:
            udp.close()
            if self._closed is not None:
                await self._closed  # the port is free again once this returns


# -- TCP --------------------------------------------------------------------------------------


class _StreamProtocol(asyncio.Protocol):
    def __init__(self, owner: TcpTransport) -> None:
        self._owner = owner

    def data_received(self, data: bytes) -> None:
        self._owner.data_received(data)

    def eof_received(self) -> bool | None:
        return None  # close our side too; connection_lost follows

    def connection_lost(self, exc: Exception | None) -> None:
        self._owner.connection_lost(exc)


class TcpTransport:
    """A TCP client (``tcp:HOST:PORT``), as to a SITL's MAVLink TCP port.

    Read by asyncio's protocol callbacks, so the link needs no reader task.
    """

    datagram = False

    def __init__(self, host: str, port: int) -> None:
        self.host = host
        self.port = port
        self._tcp: asyncio.Transport | None = None
        self._receiver: Receiver | None = None
        self._closed: asyncio.Future[None] | None = None
        self._closing = False

    @property
    def name(self) -> str:
        return f"tcp:{self.host}:{self.port}"

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._tcp is None:
            return None
        host, port = self._tcp.get_extra_info("sockname")[:2]
        return (str(host), int(port))

    async def open(self, receiver: Receiver) -> None:
        loop = asyncio.get_running_loop()
        self._receiver = receiver
        self._closing = False
        self._closed = loop.create_future()
        try:
            transport, _ = await loop.create_connection(
                lambda: _StreamProtocol(self), self.host, self.port
            )
        except OSError as exc:
            raise LinkError(f"cannot open {self.name}: {exc}") from exc
        self._tcp = transport

    def data_received(self, data: bytes) -> None:
        if self._receiver is not None:
            self._receiver.on_bytes(data, None)

    def connection_lost(self, exc: Exception | None) -> None:
        if self._closed is not None and not self._closed.done():
            self._closed.set_result(None)
        receiver = self._receiver
        if self._closing or receiver is None:
            return
        self._receiver = None
        receiver.on_lost("tcp connection closed" if exc is None else f"tcp connection lost: {exc}")

    def send(self, packet: bytes) -> str | None:
        tcp = self._tcp
        if tcp is None or tcp.is_closing():
            return "send_closed"
        tcp.write(packet)
        return None

    async def aclose(self) -> None:
        self._closing = True
        self._receiver = None
        tcp, self._tcp = self._tcp, None
        if tcp is None:
            return
        tcp.close()
        if self._closed is not None:
            # the peer may already have reset the connection; nothing is left to close then
            with contextlib.suppress(OSError):
                await self._closed


# -- serial -----------------------------------------------------------------------------------


class SerialTransport:
    """A serial device (``serial:/dev/ttyACM0:57600``): a telemetry radio or a USB FC port.

    Raises:
        ConfigError: the baud rate is not a standard one on this platform.
    """

    datagram = False
    local_address = None

    def __init__(self, device: str, baud: int) -> None:
        try:
            termios_speed(baud)
        except (ImportError, ValueError) as exc:
            raise ConfigError("connect", "url", f"'serial:{device}:{baud}': {exc}") from None
        self.device = device
        self.baud = baud
        self._port: SerialPort | None = None

    @property
    def name(self) -> str:
        return f"serial:{self.device}:{self.baud}"

    async def open(self, receiver: Receiver) -> None:
        port = SerialPort(
            self.device, self.baud, lambda data: receiver.on_bytes(data, None), receiver.on_lost
        )
        await port.open()
        self._port = port

    def send(self, packet: bytes) -> str | None:
        if self._port is None:
            return "send_closed"
        return None if self._port.write(packet) else "send_serial_refused"

    async def aclose(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            port.close()


# -- in memory --------------------------------------------------------------------------------


class MemoryTransport:
    """One end of an in-memory pair (see ``memory_pair``).

    Each send arrives whole at the other end on a later turn of the event loop, never inside
    the ``send`` call, so neither side is re-entered from its own send. Closing an end tells
    the other one it is lost, as a hung-up stream would.

    Attributes:
        dropping: while True, sends are lost silently (a radio out of range).
    """

    datagram = True
    local_address = None

    def __init__(self, name: str) -> None:
        self._name = name
        self._peer: MemoryTransport | None = None
        self._receiver: Receiver | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.dropping = False
        self.sent = 0
        self._opens = 0  # a hang-up meant for an earlier open must not end a later one

    @property
    def name(self) -> str:
        return self._name

    async def open(self, receiver: Receiver) -> None:
        self._loop = asyncio.get_running_loop()
        self._receiver = receiver
        self._opens += 1

    def send(self, packet: bytes) -> str | None:
        peer, loop = self._peer, self._loop
        if self._receiver is None or peer is None or loop is None:
            return "send_closed"
        self.sent += 1
        if not self.dropping and peer._receiver is not None:
            loop.call_soon(peer._deliver, bytes(packet))
        return None

    def _deliver(self, packet: bytes) -> None:
        if self._receiver is not None:
            self._receiver.on_bytes(packet, None)

    def _hung_up(self, reason: str, opens: int) -> None:
        receiver = self._receiver
        if receiver is None or opens != self._opens:
            return
        self._receiver = None
        receiver.on_lost(reason)

    async def aclose(self) -> None:
        if self._receiver is None:
            return
        self._receiver = None
        peer, loop = self._peer, self._loop
        if peer is not None and loop is not None and peer._receiver is not None:
            loop.call_soon(peer._hung_up, f"{self._name} closed", peer._opens)


def memory_pair(
    names: tuple[str, str] = ("companion", "autopilot"),
) -> tuple[MemoryTransport, MemoryTransport]:
    """Two connected in-memory ends: what one sends, the other receives."""
    a, b = MemoryTransport(names[0]), MemoryTransport(names[1])
    a._peer, b._peer = b, a
    return a, b
