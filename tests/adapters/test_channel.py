"""The bounded closable channel behind ``link.events()`` and ``bus.messages()``."""

from __future__ import annotations

import asyncio

import pytest

from companion.adapters.channel import Channel
from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.errors import LinkLost


@pytest.mark.asyncio
async def test_drop_oldest_then_drain_then_end() -> None:
    ch: Channel[int] = Channel(2)
    assert ch.send(1)
    assert ch.send(2)
    assert not ch.send(3)  # 1 is dropped
    assert ch.overflowed == 1
    ch.close()
    assert not ch.send(4)
    assert [i async for i in ch] == [2, 3]


@pytest.mark.asyncio
async def test_receive_wakes_on_send() -> None:
    ch: Channel[str] = Channel(4)
    waiter = asyncio.create_task(ch.receive())
    await asyncio.sleep(0)
    ch.send("x")
    assert await asyncio.wait_for(waiter, 1) == "x"


@pytest.mark.asyncio
async def test_iterators_end_when_their_owner_closes() -> None:
    async with MemoryBus(MemoryHub(), "m", 2, insecure=True) as bus:
        pass
    assert [m async for m in bus.messages()] == []


@pytest.mark.asyncio
@pytest.mark.integration
async def test_closing_the_link_fails_pending_commands_and_ends_events() -> None:
    link = MavlinkLink("udpout:127.0.0.1:9", 2, heartbeat_period_s=0.05)
    async with link:
        command = asyncio.create_task(link.command_long(400, [1.0], timeout_s=5.0, retries=0))
        await asyncio.sleep(0.05)
    with pytest.raises(LinkLost, match="link closed"):
        await command
    assert [e async for e in link.events()] == []


@pytest.mark.asyncio
async def test_close_with_an_error_raises_it_at_once_even_to_a_waiting_consumer() -> None:
    ch: Channel[int] = Channel(4)
    waiter = asyncio.create_task(ch.receive())
    await asyncio.sleep(0)
    boom = RuntimeError("producer died")
    ch.close(error=boom)
    with pytest.raises(RuntimeError, match="producer died"):
        await waiter
    ch2: Channel[int] = Channel(4)
    ch2.send(1)
    ch2.close(error=boom)
    with pytest.raises(RuntimeError):
        [i async for i in ch2]  # the failure wins over what is still queued
    ch2.reopen()
    ch2.send(2)
    assert await ch2.receive() == 1
