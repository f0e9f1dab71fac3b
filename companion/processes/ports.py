"""Free loopback ports and waiting until something accepts on one.

A port picked here is handed to a child that binds it a moment later. Asking the kernel for
"any free port" (bind to 0) draws from its ephemeral range, the same range it draws from for
every socket that sends or connects without binding: a mock, a broker client or a companion
starting beside us (other tests, another fleet) can be given our port in that moment, and the
child then fails with "Address already in use" (seen in a reliability run of two fleets at
once). So ports are drawn at random below the ephemeral range, where the kernel never puts an
unbound socket; only another caller of this module could take one, and it draws at random too.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
import time
from pathlib import Path

LOCALHOST = "127.0.0.1"

#: Where the kernel's ephemeral ports start when it does not say (Linux's default).
EPHEMERAL_LOW_DEFAULT = 32768
#: The lowest port drawn: above the well-known and the usual registered service ports.
LOWEST_PORT = 10000
#: Draws before giving up.
ATTEMPTS = 200

_draw = random.SystemRandom()


def ephemeral_low() -> int:
    """The first port of the kernel's ephemeral range (``ip_local_port_range``)."""
    try:
        low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return EPHEMERAL_LOW_DEFAULT
    return low


def _bound(kind: socket.SocketKind, host: str, port: int) -> socket.socket | None:
    sock = socket.socket(socket.AF_INET, kind)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        return None
    return sock


def bind_range(
    count: int, kind: socket.SocketKind, host: str = LOCALHOST, *, attempts: int = ATTEMPTS
) -> list[socket.socket]:
    """``count`` sockets of ``kind`` bound to consecutive ports below the ephemeral range, the
    lowest first; the caller owns them.

    Raises:
        ValueError: ``count`` < 1.
        RuntimeError: no such range found in ``attempts`` draws.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    top = ephemeral_low() - count
    if top <= LOWEST_PORT:
        raise RuntimeError(f"no room for {count} ports below the ephemeral range on {host}")
    for _ in range(attempts):
        first = _draw.randrange(LOWEST_PORT, top)
        held: list[socket.socket] = []
        for port in range(first, first + count):
            sock = _bound(kind, host, port)
            if sock is None:
                break
            held.append(sock)
        if len(held) == count:
            return held
        for sock in held:
            sock.close()
    raise RuntimeError(f"no {count} consecutive free ports on {host} in {attempts} draws")


def _free(count: int, kind: socket.SocketKind, host: str) -> int:
    held = bind_range(count, kind, host)
    first = int(held[0].getsockname()[1])
    for sock in held:
        sock.close()
    return first


def free_tcp_port(host: str = LOCALHOST) -> int:
    """A TCP port below the ephemeral range that was free a moment ago."""
    return _free(1, socket.SOCK_STREAM, host)


def free_udp_port(host: str = LOCALHOST) -> int:
    """A UDP port below the ephemeral range that was free a moment ago."""
    return _free(1, socket.SOCK_DGRAM, host)


def bind_udp_range(
    count: int, host: str = LOCALHOST, *, attempts: int = ATTEMPTS
) -> list[socket.socket]:
    """``count`` UDP sockets bound to consecutive ports (``bind_range``); the caller owns them."""
    return bind_range(count, socket.SOCK_DGRAM, host, attempts=attempts)


def free_udp_range(count: int, host: str = LOCALHOST) -> int:
    """The first of ``count`` consecutive UDP ports that were all free a moment ago."""
    return _free(count, socket.SOCK_DGRAM, host)


def tcp_accepts(port: int, host: str = LOCALHOST, timeout_s: float = 0.5) -> bool:
    """Whether a TCP connect to ``host:port`` succeeds now."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def wait_accepting(port: int, timeout_s: float, host: str = LOCALHOST) -> None:
    """Poll until a TCP connect to ``host:port`` succeeds.

    Raises:
        TimeoutError: not accepting within ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while not tcp_accepts(port, host):
        if time.monotonic() > deadline:
            raise TimeoutError(f"nothing accepts on {host}:{port} within {timeout_s:g} s")
        time.sleep(0.05)


async def wait_accepting_async(port: int, timeout_s: float, host: str = LOCALHOST) -> None:
    """:func:`wait_accepting` without blocking the event loop."""
    try:
        async with asyncio.timeout(timeout_s):
            while True:
                try:
                    _, writer = await asyncio.open_connection(host, port)
                except OSError:
                    await asyncio.sleep(0.05)
                    continue
                writer.close()
                with contextlib.suppress(OSError):
                    await writer.wait_closed()
                return
    except TimeoutError:
        raise TimeoutError(f"nothing accepts on {host}:{port} within {timeout_s:g} s") from None
