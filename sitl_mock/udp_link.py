"""A vehicle's UDP socket and the peers it sends to: the configured ones, and those it heard.

Like PX4 SITL, the vehicle sends to its configured ports (``udpin`` clients) and to every
address a valid datagram came from (``udpout`` clients); learned peers are capped, the oldest
dropped first.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any, Protocol

from sitl_mock.framing import Address, EndpointStats

LOCALHOST = "127.0.0.1"
#: Peers learned from incoming datagrams (beyond the configured ones); the oldest is dropped.
MAX_LEARNED_PEERS = 8


class DatagramLink(Protocol):
    """What a vehicle endpoint needs from its link (``UdpLink``; tests put an in-memory one)."""

    local_port: int

    async def start(self) -> None: ...

    def close(self) -> None: ...

    @property
    def peers(self) -> list[Address]: ...

    def learn(self, addr: Address) -> None: ...

    def sendto_peers(self, buf: bytes) -> None: ...


class DatagramLinkFactory(Protocol):
    """Builds a vehicle's link; ``UdpLink`` itself is the default factory."""

    def __call__(
        self,
        *,
        configured: list[Address],
        bind_port: int,
        on_datagram: Callable[[bytes, Address], None],
        stats: EndpointStats,
    ) -> DatagramLink: ...


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, link: UdpLink) -> None:
        self._link = link

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self._link.on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable from a peer that is not listening yet: harmless on UDP.
        self._link.stats.send_errors += 1


class UdpLink:
    """One bound UDP socket on 127.0.0.1; datagrams go to ``on_datagram``.

    Attributes:
        local_port: the bound port (after ``start``).
        stats: where send errors are counted.
    """

    def __init__(
        self,
        *,
        configured: list[Address],
        bind_port: int,
        on_datagram: Callable[[bytes, Address], None],
        stats: EndpointStats,
    ) -> None:
        self._configured = configured
        self._bind_port = bind_port
        self.on_datagram = on_datagram
        self.stats = stats
        self._learned: dict[Address, None] = {}
        self._transport: asyncio.DatagramTransport | None = None
        self.local_port = 0

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=(LOCALHOST, self._bind_port)
        )
        self._transport = transport
        self.local_port = int(transport.get_extra_info("sockname")[1])

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    @property
    def peers(self) -> list[Address]:
        return list(dict.fromkeys([*self._configured, *self._learned]))

    def learn(self, addr: Address) -> None:
        """A valid datagram came from ``addr``: send to it from now on."""
        if addr not in self._learned and addr not in self._configured:
            if len(self._learned) >= MAX_LEARNED_PEERS:
                del self._learned[next(iter(self._learned))]
            self._learned[addr] = None

    def sendto_peers(self, buf: bytes) -> None:
        """Send one datagram to every peer (before ``start`` and after ``close``: to none)."""
        if self._transport is None:
            return
        for peer in self.peers:
            try:
                self._transport.sendto(buf, peer)
            except OSError:
                self.stats.send_errors += 1
