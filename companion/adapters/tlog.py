"""The two-direction MAVLink telemetry log (``.tlog``), as QGroundControl and pymavlink read it.

A tlog has no header: each record is an 8-byte big-endian UNIX timestamp in microseconds followed
by one raw MAVLink packet. pymavlink's own logger records neither UDP traffic nor
anything sent, so the link records both directions itself. The two low bits of the timestamp are
the "link" number pymavlink exposes as ``msg._link`` (and ``mavlogdump --link`` filters on); we use
them for the direction, so a replay can pick the vehicle's side only.

``read_tlog`` reads any tlog (ours, MAVProxy's, QGroundControl's): it frames each record by the
packet's own length, checks the CRC of every message the common dialect knows, passes the
others on undecoded (a foreign log's vendor messages), and stops with ``TlogCorrupt`` naming
the byte offset of the first record that is cut short or damaged, after yielding every record
before it.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from types import TracebackType
from typing import Self

from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.log_file import AppendOnlyFile

#: The MAVLink start bytes (v2, v1) and their header lengths (magic included).
_V2_MAGIC, _V1_MAGIC = 0xFD, 0xFE
_HEADER = {_V2_MAGIC: 10, _V1_MAGIC: 6}
_CRC_BYTES = 2
_SIGNATURE_BYTES = 13
_STAMP_BYTES = 8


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


class TlogCorrupt(ValueError):
    """A tlog record that is cut short or damaged.

    Attributes:
        path: the file.
        offset: the byte offset of the record (its timestamp's first byte).
        reason: what is wrong there.
    """

    def __init__(self, path: Path, offset: int, reason: str) -> None:
        super().__init__(f"{path}: corrupt record at byte offset {offset}: {reason}")
        self.path, self.offset, self.reason = path, offset, reason


@dataclass(frozen=True, slots=True)
class TlogRecord:
    """One record: where it starts, its timestamp, the raw packet and what it decodes to.

    Attributes:
        offset: byte offset of the record in the file.
        usec: the stamp, µs since the UNIX epoch (its two low bits are our direction).
        packet: the raw MAVLink packet, signature included.
        message: the decoded message, None when the dialect does not know its id.
    """

    offset: int
    usec: int
    packet: bytes
    message: mavlink.MAVLink_message | None

    @property
    def time_s(self) -> float:
        """The stamp in UNIX seconds."""
        return self.usec / 1e6

    @property
    def direction(self) -> Direction:
        """The direction our writer stored (meaningless in a foreign log)."""
        return Direction(self.usec & 1)


def _packet_length(data: bytes, start: int) -> int | None:
    """The length of the packet at ``start``, None when no MAVLink packet starts there."""
    magic = data[start]
    if magic not in _HEADER:
        return None
    if start + 2 >= len(data):
        return _HEADER[magic] + _CRC_BYTES  # too short for its header: reported as truncated
    length = _HEADER[magic] + data[start + 1] + _CRC_BYTES
    if magic == _V2_MAGIC and data[start + 2] & mavlink.MAVLINK_IFLAG_SIGNED:
        length += _SIGNATURE_BYTES
    return length


def read_tlog(path: str | Path) -> Iterator[TlogRecord]:
    """Every record of the tlog at ``path``, in file order.

    Raises:
        TlogCorrupt: at the first record that is truncated, does not start a MAVLink packet,
            or fails its CRC (after every record before it was yielded).
        OSError: the file cannot be read.
    """
    path = Path(path)
    data = path.read_bytes()
    mav = mavlink.MAVLink(None)
    offset = 0
    while offset < len(data):
        start = offset + _STAMP_BYTES
        if start >= len(data):
            raise TlogCorrupt(path, offset, f"truncated: {len(data) - offset} bytes, no packet")
        length = _packet_length(data, start)
        if length is None:
            raise TlogCorrupt(path, offset, f"no MAVLink packet (byte 0x{data[start]:02x})")
        end = start + length
        if end > len(data):
            raise TlogCorrupt(
                path, offset, f"truncated: packet of {length} bytes, {len(data) - start} left"
            )
        packet = data[start:end]
        try:
            message = mav.decode(bytearray(packet))
        except mavlink.MAVError as exc:
            raise TlogCorrupt(path, offset, str(exc)) from exc
        kind = message.get_type()
        known = kind != "BAD_DATA" and not kind.startswith("UNKNOWN_")
        (usec,) = struct.unpack_from(">Q", data, offset)
        yield TlogRecord(offset, usec, packet, message if known else None)
        offset = end
