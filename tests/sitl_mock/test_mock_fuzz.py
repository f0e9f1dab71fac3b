"""100 000 random and mutated datagrams at a vehicle port: it survives and keeps count."""

from __future__ import annotations

import asyncio
import math
import random
import socket
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sitl_mock_testkit import MavClient, free_udp_port, running_server, write_small_mission

from sitl_mock.serve import ServeConfig

pytestmark = pytest.mark.integration

SYSID = 2
DATAGRAMS = 100_000
#: Datagrams per burst before waiting for the vehicle to catch up: small enough that the
#: kernel's socket buffer never overflows, so every datagram sent is one received.
BURST = 100

_FLOATS = [0.0, 1.0, -1.0, 0.5, 1e9, -1e9, 3.4e38, math.nan, math.inf, -math.inf, 129.0, 6.0]
_COMMANDS = [0, 20, 21, 22, 176, 400, 511, 512, 520, 31000, 65535]
_PARAMS = [b"MIS_TAKEOFF_ALT", b"COM_OF_LOSS_T", b"COM_DISARM_PRFLT", b"NOPE", b"", b"X" * 16]


def _f(rng: random.Random) -> float:
    return rng.choice(_FLOATS) if rng.random() < 0.6 else rng.uniform(-1e4, 1e4)


def _valid_message(mav: Any, rng: random.Random) -> Any:
    target = rng.choice([0, SYSID, SYSID, 3, 255])
    kind = rng.randrange(12)
    if kind == 0:
        return mav.command_long_encode(
            target, rng.choice([0, 1, 191]), rng.choice(_COMMANDS), 0, *[_f(rng) for _ in range(7)]
        )
    if kind == 1:
        return mav.command_int_encode(
            target,
            1,
            rng.randrange(20),
            rng.choice(_COMMANDS),
            0,
            0,
            *[_f(rng) for _ in range(4)],
            rng.randrange(-(2**31), 2**31),
            rng.randrange(-(2**31), 2**31),
            _f(rng),
        )
    if kind == 2:
        return mav.set_position_target_local_ned_encode(
            0,
            target,
            1,
            rng.randrange(12),
            rng.choice([0x09F8, 0x0DF8, 0x0DC0, rng.randrange(65536)]),
            *[_f(rng) for _ in range(11)],
        )
    if kind == 3:
        return mav.set_position_target_global_int_encode(
            0,
            target,
            1,
            rng.choice([0, 3, 5, 6, 11]),
            rng.choice([0x09F8, rng.randrange(65536)]),
            rng.randrange(-(2**31), 2**31),
            rng.randrange(-(2**31), 2**31),
            *[_f(rng) for _ in range(9)],
        )
    if kind == 4:
        return mav.param_set_encode(target, 1, rng.choice(_PARAMS), _f(rng), rng.randrange(12))
    if kind == 5:
        return mav.param_request_read_encode(
            target, 1, rng.choice(_PARAMS), rng.choice([-1, 0, 3, 4, 99, 32767])
        )
    if kind == 6:
        return mav.timesync_encode(rng.choice([0, 1, -5]), rng.randrange(-(2**63), 2**63))
    if kind == 7:
        return mav.ping_encode(rng.randrange(2**64), rng.randrange(2**32), target, 0)
    if kind == 8:
        return mav.heartbeat_encode(18, 8, 0, 0, 4, 3)
    if kind == 9:  # valid messages the vehicle has no use for
        return mav.attitude_encode(1, *[_f(rng) for _ in range(6)])
    if kind == 10:
        return mav.gps_raw_int_encode(1, 3, 1, 2, 3, 4, 5, 6, 7, 8)
    return mav.statustext_encode(rng.randrange(8), b"fuzz")


def make_datagrams(n: int, seed: int = 1234) -> list[bytes]:
    rng = random.Random(seed)
    mav = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=191)
    pool = []
    for _ in range(2000):
        msg = _valid_message(mav, rng)
        pool.append(bytes(msg.pack(mav, force_mavlink1=rng.random() < 0.1)))
    out: list[bytes] = []
    for _ in range(n):
        r = rng.random()
        base = rng.choice(pool)
        if r < 0.2:
            out.append(rng.randbytes(rng.randrange(0, 281)))
        elif r < 0.5:
            data = bytearray(base)
            for _ in range(rng.randint(1, 4)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            out.append(bytes(data))
        elif r < 0.7:
            out.append(base[: rng.randrange(0, len(base))])
        elif r < 0.9:
            out.append(base)
        elif r < 0.95:
            out.append(base + rng.choice(pool))
        else:
            out.append(base + rng.randbytes(rng.randrange(1, 20)))
    return out


@pytest.mark.asyncio
async def test_flood_of_bad_datagrams(tmp_path: Path) -> None:
    port = free_udp_port()
    config = ServeConfig(
        mission_path=write_small_mission(tmp_path),
        speed=4.0,
        base_port=port - SYSID + 1,
        out_dir=tmp_path / "run",
        grace_s=0.1,
    )
    datagrams = make_datagrams(DATAGRAMS)
    async with MavClient.listening(port) as client, running_server(config) as server:
        await client.wait_for("HEARTBEAT")
        ep = server.endpoint(SYSID)
        vehicle = ("127.0.0.1", ep.local_port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.setblocking(False)
            for start in range(0, DATAGRAMS, BURST):
                for data in datagrams[start : start + BURST]:
                    sock.sendto(data, vehicle)
                target = start + min(BURST, DATAGRAMS - start)
                for _ in range(100_000):  # yield until the vehicle has read the burst
                    if ep.stats.datagrams >= target:
                        break
                    await asyncio.sleep(0)
                else:
                    raise AssertionError(f"vehicle stuck at {ep.stats.datagrams} of {target}")
        stats = ep.stats
        assert stats.datagrams == DATAGRAMS
        assert stats.parsed + stats.bad_datagrams == stats.datagrams
        assert stats.bad_datagrams > 0.4 * DATAGRAMS
        assert stats.parsed > 0.2 * DATAGRAMS
        assert stats.handler_errors == 0
        assert stats.rejected_setpoints > 0
        assert stats.ignored_other_sysid > 0
        # Still alive: answers a PING and keeps sending heartbeats.
        since = client.mark()
        client.send(client.mav.ping_encode(777, 1, 0, 0), to=vehicle)
        await client.wait_for("PING", lambda m: m.time_usec == 777, since=since)
        await client.wait_for("HEARTBEAT", since=since, timeout_s=3.0)
        assert stats.datagrams == DATAGRAMS + 1
        assert stats.parsed + stats.bad_datagrams == stats.datagrams
