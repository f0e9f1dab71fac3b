"""Tlogs as other tools write them: pymavlink-encoded packets behind ``>Q`` µs stamps, the way
MAVProxy logs (no direction bits, a ground station's packets mixed in)."""

from __future__ import annotations

import struct
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

#: 2026-01-01 00:00:00 UTC, with odd microseconds: a foreign stamp's low bits mean nothing.
START_USEC = 1_767_225_600_000_001
LAT0_DEGE7, LON0_DEGE7 = 473_977_000, 85_456_000
SYSID = 1


def write_foreign_tlog(
    path: Path, *, seconds: float = 20.0, rate_hz: float = 10.0, with_unknown: bool = True
) -> list[int]:
    """A vehicle (sysid 1) flying north for ``seconds``: HEARTBEAT at 1 Hz, GLOBAL_POSITION_INT
    at ``rate_hz``; a GCS heartbeat every second and, optionally, one message of an id the common
    dialect does not know. Returns the record offsets."""
    vehicle = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    out = bytearray()
    offsets: list[int] = []

    def put(usec: int, packet: bytes) -> None:
        offsets.append(len(out))
        out.extend(struct.pack(">Q", usec) + packet)

    count = round(seconds * rate_hz)
    for i in range(count + 1):
        t_ms = round(i * 1000 / rate_hz)
        usec = START_USEC + t_ms * 1000
        if i % round(rate_hz) == 0:
            put(usec, mavlink.MAVLink_heartbeat_message(2, 12, 129, 0, 4, 3).pack(vehicle))
            put(usec + 7, mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs))
        if with_unknown and i == count // 2:
            # a vendor message (id 0x7777): framed like any v2 packet, unknown to the dialect
            payload = bytes(4)
            header = bytes([0xFD, len(payload), 0, 0, 0, SYSID, 1, 0x77, 0x77, 0x00])
            put(usec + 3, header + payload + b"\x00\x00")
        msg = mavlink.MAVLink_global_position_int_message(
            t_ms, LAT0_DEGE7 + 90 * i, LON0_DEGE7, 500_000, 20_000, 100, 0, 0, 0
        )
        put(usec + 11, msg.pack(vehicle))
    path.write_bytes(bytes(out))
    return offsets
