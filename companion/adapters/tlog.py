"""The two-direction MAVLink telemetry log (``.tlog``), as QGroundControl and pymavlink read it.

A tlog has no header: each record is an 8-byte big-endian UNIX timestamp in microseconds followed
by one raw MAVLink packet. pymavlink's own logger records neither UDP traffic nor
anything sent, so the link records both directions itself. The two low bits of the timestamp are
the "link" number pymavlink exposes as ``msg._link`` (and ``mavlogdump --link`` filters on); we use
them for the direction, so a replay can pick the vehicle's side only.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from enum import IntEnum
from pathlib import Path
from types import TracebackType
from typing import Self

from companion.adapters.log_file import AppendOnlyFile


class Direction(IntEnum):
    """Which way a packet went; stored in the timestamp's two low bits."""

    FROM_VEHICLE = 0
    TO_VEHICLE = 1


def tlog_record(packet: bytes, direction: Direction, time_s: float) -> bytes:
    """One tlog record: ``>Q`` µs timestamp (low 2 bits = direction) + the packet."""
    usec = (int(time_s * 1e6) & ~3) | int(direction)
    return struct.pack(">Q", usec) + packet


class TlogWriter:
    """Async context manager that appends tlog records to a file without blocking the loop.

    Args:
        path: the ``.tlog`` file (appended to; parents created).
        wall_clock: UNIX time source for the stamps (injectable for tests).
    """

    def __init__(self, path: str | Path, wall_clock: Callable[[], float] = time.time) -> None:
        self._file = AppendOnlyFile(path)
        self._wall_clock = wall_clock
        self.records = 0

    @property
    def path(self) -> Path:
        """The file written."""
        return self._file.path

    def record(self, packet: bytes, direction: Direction) -> None:
        """Log one raw packet now."""
        self._file.write(tlog_record(packet, direction, self._wall_clock()))
        self.records += 1

    async def flush(self) -> None:
        """Push buffered records to disk."""
        await self._file.flush()

    async def __aenter__(self) -> Self:
        await self._file.__aenter__()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self._file.__aexit__(exc_type, exc, tb)
