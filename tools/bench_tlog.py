"""Reading a live companion's tlog for the companion benchmark (``tools/bench_companion.py``).

Setpoint counts from the companion's own tlog, and the tail-reading that tells when each
companion began to track. The reaction time comes from the decision log instead
(``tools/bench_decisions.py``).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SET_POSITION_TARGET_LOCAL_NED_ID = 84
ADSB_VEHICLE_ID = 246
VEHICLE_COMPID = 1
COMPANION_COMPID = 191


@dataclass(frozen=True, slots=True)
class Record:
    """One tlog record: stamp (UNIX s), message id, sender component and the raw packet."""

    time_s: float
    msgid: int
    compid: int
    packet: bytes


class TlogReader:
    """Reads the complete records appended to a tlog since the last call.

    Our own splitter rather than ``mavutil.mavlink_connection``: it can tail a file that is still
    being written (the companion flushes every 0.25 s, possibly mid-record) and it decodes only
    the two message types we need, which keeps the analysis of 8 x 150 Hz logs quick.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._pending = b""

    def read_new(self) -> list[Record]:
        try:
            with self.path.open("rb") as fh:
                fh.seek(self._offset)
                data = fh.read()
        except FileNotFoundError:
            return []
        self._offset += len(data)
        buf = self._pending + data
        records: list[Record] = []
        i = 0
        while len(buf) - i >= 8 + 6:
            p = i + 8
            magic = buf[p]
            if magic == 0xFD:  # MAVLink 2: 10-byte header, CRC, optional 13-byte signature
                if len(buf) - p < 10:
                    break
                size = 12 + buf[p + 1] + (13 if buf[p + 2] & 0x01 else 0)
                compid = buf[p + 6]
                msgid = int.from_bytes(buf[p + 7 : p + 10], "little")
            elif magic == 0xFE:  # MAVLink 1: 6-byte header, CRC
                size = 8 + buf[p + 1]
                compid = buf[p + 4]
                msgid = buf[p + 5]
            else:
                i += 1  # not a record boundary (a torn file): resynchronise byte by byte
                continue
            if len(buf) - p < size:
                break
            (usec,) = struct.unpack_from(">Q", buf, i)
            records.append(Record(usec / 1e6, msgid, compid, bytes(buf[p : p + size])))
            i = p + size
        self._pending = buf[i:]
        return records


def setpoint_position(codec: Any, packet: bytes) -> tuple[float, float, float] | None:
    """(x, y, z) of a SET_POSITION_TARGET_LOCAL_NED packet, None if it does not decode."""
    try:
        msg = codec.decode(bytearray(packet))
    except Exception:  # a corrupt packet is skipped, like pymavlink's robust parsing does
        return None
    return (float(msg.x), float(msg.y), float(msg.z))


@dataclass
class LinkStats:
    """What one companion's tlog says about the window: outgoing setpoints."""

    setpoints: int = 0


def analyse_tlog(path: Path, window: tuple[float, float]) -> LinkStats:
    """Count the setpoints the companion sent within ``window`` (UNIX seconds)."""
    t0, t1 = window
    stats = LinkStats()
    for rec in TlogReader(path).read_new():
        if rec.msgid != SET_POSITION_TARGET_LOCAL_NED_ID or rec.compid != COMPANION_COMPID:
            continue
        if rec.time_s > t1:
            break  # after the window: the shutdown hold
        if rec.time_s >= t0:
            stats.setpoints += 1
    return stats
