"""Hostile input for the companion's two doors: noise, broken and CRC-valid MAVLink frames,
and malformed MQTT payloads (pure generators, seeded by the caller's ``random.Random``).

``tools/bench_fuzz.py`` measures with them and the adapter tests assert with them; they live in
a package because tools and tests never import each other.
"""

from __future__ import annotations

import json
import random
import struct
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.generator.mavcrc import x25crc

MESSAGE_IDS = sorted(mavlink.mavlink_map)


def random_bytes(rng: random.Random) -> bytes:
    """Noise, 1..299 bytes."""
    return rng.randbytes(rng.randrange(1, 300))


def valid_crc_frame(rng: random.Random, seq: int, sysid: int = 2) -> bytes:
    """A MAVLink 2 frame from ``sysid``/1 with a correct CRC and a random payload: perfect
    framing, any content."""
    msg_id = rng.choice(MESSAGE_IDS)
    spec = mavlink.mavlink_map[msg_id]
    payload = rng.randbytes(rng.randrange(1, spec.unpacker.size + 1))
    header = struct.pack(
        "<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq % 256, sysid, 1, msg_id & 0xFFFF, msg_id >> 16
    )
    crc = x25crc(header[1:] + payload)
    crc.accumulate(bytes([spec.crc_extra]))
    return header + payload + struct.pack("<H", crc.crc)


def mutated(rng: random.Random, good: bytes) -> bytes:
    """A good frame with flipped bits, cut short, a wrong length byte, or another spliced on."""
    data = bytearray(good)
    kind = rng.randrange(4)
    if kind == 0:
        for _ in range(rng.randrange(1, 4)):
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
    elif kind == 1:
        del data[rng.randrange(1, len(data)) :]
    elif kind == 2:
        data[1] = rng.randrange(256)
    else:
        data += good[: rng.randrange(1, len(good))]
    return bytes(data)


def state_payload(sysid: int, seq: int, epoch: int = 100) -> bytes:
    """A valid ``uav/<sysid>/state`` payload."""
    return json.dumps(
        {
            "v": 1,
            "type": "state",
            "sysid": sysid,
            "epoch": epoch,
            "seq": seq,
            "t": time.time(),
            "position_ned": {"north_m": 0, "east_m": 0, "down_m": -20},
            "position_cells": [0.5, 0.5],
            "cell": [0, 0],
            "velocity_ned": {"north_m_s": 0, "east_m_s": 0, "down_m_s": 0},
            "role": "helper",
            "planner": "straight",
            "status": "tracking",
        }
    ).encode()


def malformed_payloads(rng: random.Random, count: int) -> list[bytes]:
    """Bad JSON, wrong types, NaN, out-of-range numbers, 1 MB, deep nesting, in turn."""
    good = json.loads(state_payload(7, 1))
    kinds: list[Callable[[], bytes]] = [
        lambda: rng.randbytes(rng.randrange(1, 200)),
        lambda: b"{" + rng.randbytes(20),
        lambda: json.dumps({**good, "seq": "seven"}).encode(),
        lambda: json.dumps({**good, "sysid": -3}).encode(),
        lambda: json.dumps({**good, "t": None}).encode(),
        lambda: json.dumps({**good, "position_cells": [1e400, 0]}).encode(),
        lambda: json.dumps(good).replace('"east_m": 0', '"east_m": NaN').encode(),
        lambda: json.dumps({**good, "type": "nope"}).encode(),
        lambda: json.dumps([good]).encode(),
        lambda: b"[" * rng.choice([100, 990, 100_000]),
        lambda: b'{"a":' * 5000 + b"1" + b"}" * 5000,
        lambda: b'"' + b"x" * (1 << 20) + b'"',
    ]
    return [kinds[i % len(kinds)]() for i in range(count)]
