"""Reading a live companion's tlog for the companion benchmark (``tools/bench_companion.py``).

Setpoint counts and the sighting-to-new-setpoint latency, from the companion's own tlog: the
receive and the send stamps come from one clock. The measurement itself is described in
``tools/bench_companion.py``'s docstring.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GridFrame
from companion.core.grid import Cell
from companion.protocol.sensing import target_sighting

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
    """What one companion's tlog says about the window."""

    setpoints: int = 0
    changed_setpoints: int = 0
    sightings: int = 0
    latencies_s: list[float] = field(default_factory=list)
    unresolved: int = 0
    #: latencies from the first sighting of the target in a new cell (a decision must change)
    new_cell_latencies_s: list[float] = field(default_factory=list)


def sighting_cell(codec: Any, packet: bytes, frame: GridFrame) -> Cell | None:
    """The target's cell in an ADSB_VEHICLE packet, None if it does not decode or is flagged."""
    try:
        msg = codec.decode(bytearray(packet))
        return target_sighting(msg, frame, 0.0).cell
    except Exception:  # corrupt, or coordinates flagged invalid: not a usable sighting
        return None


def analyse_tlog(
    path: Path, window: tuple[float, float], horizon_s: float, frame: GridFrame
) -> LinkStats:
    """Count setpoints and measure sighting-to-new-setpoint latencies within ``window``."""
    t0, t1 = window
    codec = mavlink.MAVLink(None)
    stats = LinkStats()
    previous: tuple[float, float, float] | None = None
    last_cell: Cell | None = None
    # sampled sightings still waiting for a changed setpoint: (time, first in a new cell?)
    pending: list[tuple[float, bool]] = []
    for rec in TlogReader(path).read_new():
        if rec.msgid == ADSB_VEHICLE_ID and rec.compid == VEHICLE_COMPID:
            cell = sighting_cell(codec, rec.packet, frame)
            new_cell = cell is not None and last_cell is not None and cell != last_cell
            last_cell = cell if cell is not None else last_cell
            if t0 <= rec.time_s <= t1 - horizon_s:
                stats.sightings += 1
                pending.append((rec.time_s, new_cell))
        elif rec.msgid == SET_POSITION_TARGET_LOCAL_NED_ID and rec.compid == COMPANION_COMPID:
            position = setpoint_position(codec, rec.packet)
            if position is None:
                continue
            changed = previous is not None and position != previous
            previous = position
            if rec.time_s > t1:
                break  # after the window: the shutdown hold would fake a decision
            if rec.time_s < t0:
                continue
            stats.setpoints += 1
            if not changed:
                continue
            stats.changed_setpoints += 1
            for ts, new_cell in pending:
                stats.latencies_s.append(rec.time_s - ts)
                if new_cell:
                    stats.new_cell_latencies_s.append(rec.time_s - ts)
            pending = []
    stats.unresolved = len(pending)
    return stats
