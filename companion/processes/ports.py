"""Free loopback ports and waiting until something accepts on one."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import time

LOCALHOST = "127.0.0.1"


def free_tcp_port(host: str = LOCALHOST) -> int:
    """A TCP port that was free a moment ago (a caller that loses the race retries)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def free_udp_port(host: str = LOCALHOST) -> int:
    """A UDP port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def bind_udp_range(
    count: int, host: str = LOCALHOST, *, attempts: int = 100
) -> list[socket.socket]:
    """``count`` UDP sockets bound to consecutive ports, the lowest first; the caller owns them.

    Raises:
        ValueError: ``count`` < 1.
        RuntimeError: no such range found in ``attempts`` tries.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    for _ in range(attempts):
        first = free_udp_port(host)
        if first + count - 1 > 65535:
            continue
        held: list[socket.socket] = []
        try:
            for port in range(first, first + count):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                held.append(sock)
                sock.bind((host, port))
        except OSError:
            for sock in held:
                sock.close()
            continue
        return held
    raise RuntimeError(f"no {count} consecutive free UDP ports on {host}")


def free_udp_range(count: int, host: str = LOCALHOST) -> int:
    """The first of ``count`` consecutive UDP ports that were all free a moment ago."""
    held = bind_udp_range(count, host)
    first = int(held[0].getsockname()[1])
    for sock in held:
        sock.close()
    return first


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
