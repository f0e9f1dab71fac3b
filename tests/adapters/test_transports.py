"""The transports under the link: the in-memory pair's delivery rules, and UDP/TCP basics."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest

from companion.adapters.connection_url import parse_connection_url
from companion.adapters.tcp_server import TcpServerTransport
from companion.adapters.transport_select import transport_for
from companion.adapters.transports import (
    MemoryTransport,
    Receiver,
    SerialTransport,
    TcpTransport,
    UdpTransport,
    memory_pair,
)
from companion.errors import ConfigError, LinkError


@dataclass
class Inbox:
    """Records what a transport delivers."""

    chunks: list[bytes] = field(default_factory=list)
    sources: list[tuple[str, int] | None] = field(default_factory=list)
    lost: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    valid: bool = True

    def receiver(self) -> Receiver:
        return Receiver(self._on_bytes, self.lost.append, self.errors.append)

    def _on_bytes(self, data: bytes, source: tuple[str, int] | None) -> bool:
        self.chunks.append(data)
        self.sources.append(source)
        return self.valid


async def _turns(n: int = 3) -> None:
    for _ in range(n):
        await asyncio.sleep(0)


@pytest.mark.asyncio
async def test_memory_pair_delivers_whole_sends_in_order_on_a_later_turn() -> None:
    a, b = memory_pair()
    inbox_a, inbox_b = Inbox(), Inbox()
    await a.open(inbox_a.receiver())
    await b.open(inbox_b.receiver())
    assert a.send(b"one") is None
    assert b.send(b"back") is None
    assert a.send(b"two") is None
    assert inbox_b.chunks == []  # never inside send: no re-entry into the sender's caller
    await _turns()
    assert inbox_b.chunks == [b"one", b"two"]
    assert inbox_a.chunks == [b"back"]
    assert (a.datagram, a.local_address) == (True, None)


@pytest.mark.asyncio
async def test_memory_pair_dropping_loses_sends_silently() -> None:
    a, b = memory_pair()
    inbox = Inbox()
    await a.open(Inbox().receiver())
    await b.open(inbox.receiver())
    a.dropping = True
    assert a.send(b"lost") is None
    a.dropping = False
    assert a.send(b"kept") is None
    await _turns()
    assert inbox.chunks == [b"kept"]
    assert a.sent == 2


@pytest.mark.asyncio
async def test_closing_one_end_tells_the_other_it_is_lost() -> None:
    a, b = memory_pair(("companion", "autopilot"))
    inbox_a, inbox_b = Inbox(), Inbox()
    await a.open(inbox_a.receiver())
    await b.open(inbox_b.receiver())
    await b.aclose()
    await _turns()
    assert inbox_a.lost == ["autopilot closed"]
    assert inbox_b.lost == []  # our own close is no loss
    assert a.send(b"x") == "send_closed"  # the other end's receiver is gone with the loss
    assert b.send(b"x") == "send_closed"


@pytest.mark.asyncio
async def test_both_ends_reopen_after_a_hang_up() -> None:
    a, b = memory_pair()
    first = Inbox()
    await a.open(Inbox().receiver())
    await b.open(first.receiver())
    await a.aclose()
    await _turns()
    assert first.lost == ["companion closed"]
    inbox = Inbox()
    await b.open(inbox.receiver())
    await a.open(Inbox().receiver())
    a.send(b"again")
    await _turns()
    assert inbox.chunks == [b"again"]


@pytest.mark.asyncio
async def test_udpin_replies_only_to_a_sender_that_said_something_valid() -> None:
    server = UdpTransport("127.0.0.1", 0, listen=True)
    inbox = Inbox(valid=False)
    await server.open(inbox.receiver())
    try:
        address = server.local_address
        assert address is not None
        client = UdpTransport(*address, listen=False)
        client_inbox = Inbox()
        await client.open(client_inbox.receiver())
        try:
            assert server.send(b"to nobody") == "send_no_peer"
            client.send(b"noise")
            async with asyncio.timeout(2):
                while not inbox.chunks:  # noqa: ASYNC110
                    await asyncio.sleep(0.01)
            assert server.send(b"still nobody") == "send_no_peer"
            inbox.valid = True
            client.send(b"hello")
            async with asyncio.timeout(2):
                while len(inbox.chunks) < 2:  # noqa: ASYNC110
                    await asyncio.sleep(0.01)
            assert server.send(b"reply") is None
            async with asyncio.timeout(2):
                while not client_inbox.chunks:  # noqa: ASYNC110
                    await asyncio.sleep(0.01)
            assert client_inbox.chunks == [b"reply"]
        finally:
            await client.aclose()
    finally:
        await server.aclose()
    assert server.send(b"x") == "send_closed"
    assert server.local_address is None


async def _until(predicate: Callable[[], bool]) -> None:
    async with asyncio.timeout(2):
        while not predicate():  # noqa: ASYNC110
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
async def test_udpin_keeps_replying_to_the_first_believed_sender() -> None:
    server = UdpTransport("127.0.0.1", 0, listen=True)
    inbox = Inbox()  # believes everything: the transport alone must not follow a spoofer
    await server.open(inbox.receiver())
    address = server.local_address
    assert address is not None
    vehicle, spoofer = (UdpTransport(*address, listen=False) for _ in range(2))
    vehicle_inbox, spoofer_inbox = Inbox(), Inbox()
    await vehicle.open(vehicle_inbox.receiver())
    await spoofer.open(spoofer_inbox.receiver())
    try:
        vehicle.send(b"vehicle")
        await _until(lambda: len(inbox.chunks) == 1)
        for _ in range(5):
            spoofer.send(b"spoofer")
        await _until(lambda: len(inbox.chunks) == 6)
        # every datagram came with its sender's address, and they are two
        assert inbox.sources[0] == vehicle.local_address
        assert set(inbox.sources[1:]) == {spoofer.local_address}
        assert server.send(b"reply") is None
        await _until(lambda: bool(vehicle_inbox.chunks))
        await asyncio.sleep(0.05)
        assert vehicle_inbox.chunks == [b"reply"]
        assert spoofer_inbox.chunks == []
        # a reopened socket starts a new conversation
        await server.aclose()
        server.port = address[1]
        await server.open(inbox.receiver())
        spoofer.send(b"first now")
        await _until(lambda: len(inbox.chunks) == 7)
        assert server.send(b"reply") is None
        await _until(lambda: bool(spoofer_inbox.chunks))
    finally:
        await vehicle.aclose()
        await spoofer.aclose()
        await server.aclose()


@pytest.mark.asyncio
async def test_tcp_reports_the_peer_hanging_up_once() -> None:
    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writer.write(b"hello")
        await writer.drain()
        writer.close()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    async with server:
        tcp = TcpTransport("127.0.0.1", port)
        inbox = Inbox()
        await tcp.open(inbox.receiver())
        async with asyncio.timeout(2):
            while not inbox.lost:  # noqa: ASYNC110
                await asyncio.sleep(0.01)
        await tcp.aclose()
    assert b"".join(inbox.chunks) == b"hello"
    assert inbox.lost == ["tcp connection closed"]
    assert tcp.send(b"x") == "send_closed"


@pytest.mark.asyncio
async def test_tcp_refused_is_a_link_error() -> None:
    server = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    server.close()
    await server.wait_closed()
    with pytest.raises(LinkError, match=f"tcp:127.0.0.1:{port}"):
        await TcpTransport("127.0.0.1", port).open(Inbox().receiver())


@pytest.mark.parametrize(
    ("url", "kind", "name"),
    [
        pytest.param("udpin:127.0.0.1:14540", UdpTransport, "udpin:127.0.0.1:14540", id="udpin"),
        pytest.param("udpout:10.0.0.2:14550", UdpTransport, "udpout:10.0.0.2:14550", id="udpout"),
        pytest.param("tcp:127.0.0.1:5760", TcpTransport, "tcp:127.0.0.1:5760", id="tcp"),
        pytest.param("tcpin:0.0.0.0:5760", TcpServerTransport, "tcpin:0.0.0.0:5760", id="tcpin"),
        pytest.param("udp://:14540", UdpTransport, "udpin:0.0.0.0:14540", id="mavsdk-udp"),
        pytest.param(
            "/dev/ttyUSB0,57600", SerialTransport, "serial:/dev/ttyUSB0:57600", id="serial"
        ),
    ],
)
def test_transport_for_a_url(url: str, kind: type, name: str) -> None:
    transport = transport_for(parse_connection_url(url))
    assert isinstance(transport, kind)
    assert transport.name == name


def test_an_unknown_baud_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="12345"):
        transport_for(parse_connection_url("serial:/dev/ttyUSB0:12345"))


def test_memory_transports_are_named() -> None:
    a, b = memory_pair(("uav2", "px4"))
    assert isinstance(a, MemoryTransport)
    assert (a.name, b.name) == ("uav2", "px4")


@pytest.mark.asyncio
async def test_a_hang_up_does_not_end_a_later_open() -> None:
    a, b = memory_pair()
    first, second = Inbox(), Inbox()
    await a.open(Inbox().receiver())
    await b.open(first.receiver())
    await a.aclose()
    await b.open(second.receiver())  # before the hang-up is delivered
    await a.open(Inbox().receiver())
    await _turns()
    assert first.lost == second.lost == []
    a.send(b"still here")
    await _turns()
    assert second.chunks == [b"still here"]
