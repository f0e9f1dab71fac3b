"""``tcpin:``: the TCP server transport takes its first peer as the link, and only that one."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import pytest

from companion.adapters.tcp_server import TcpServerTransport
from companion.adapters.transports import Receiver
from companion.errors import LinkError


class Inbox:
    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.lost: list[str] = []

    def receiver(self) -> Receiver:
        return Receiver(self._on_bytes, self.lost.append, lambda _reason: None)

    def _on_bytes(self, data: bytes, source: tuple[str, int] | None) -> bool:
        assert source is None  # one peer: nothing to lock onto
        self.chunks.append(data)
        return True


async def _until(condition: Callable[[], object], timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not condition():  # noqa: ASYNC110
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
async def test_the_first_peer_is_the_link_and_a_second_is_turned_away() -> None:
    server, inbox = TcpServerTransport("127.0.0.1", 0), Inbox()
    await server.open(inbox.receiver())
    assert server.send(b"early") == "send_no_peer"
    address = server.local_address
    assert address is not None
    reader, writer = await asyncio.open_connection(*address)
    try:
        writer.write(b"from the autopilot")
        await writer.drain()
        await _until(lambda: inbox.chunks)
        assert server.send(b"to the autopilot") is None
        assert await reader.readexactly(16) == b"to the autopilot"
        intruder_reader, intruder = await asyncio.open_connection(*address)
        assert await intruder_reader.read() == b""  # closed at once
        intruder.close()
        writer.close()
        await _until(lambda: inbox.lost)
    finally:
        writer.close()
        await server.aclose()
    assert b"".join(inbox.chunks) == b"from the autopilot"
    assert inbox.lost == ["tcp peer closed"]
    assert server.send(b"x") == "send_closed"


@pytest.mark.asyncio
async def test_a_port_in_use_is_a_link_error() -> None:
    holder = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
    port = holder.sockets[0].getsockname()[1]
    async with holder:
        with pytest.raises(LinkError, match=f"tcpin:127.0.0.1:{port}"):
            await TcpServerTransport("127.0.0.1", port).open(Inbox().receiver())
