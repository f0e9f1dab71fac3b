"""MAVLink 2 signing at a mock vehicle (reliability matrix T7 and T8 in docs/architecture.md), over real UDP."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink
from sitl_mock_testkit import MavClient, free_udp_port, running_server, write_small_mission

from companion.core.signing import install_signing, signing_timestamp
from sitl_mock.serve import ServeConfig, Server

pytestmark = pytest.mark.integration

SYSID = 2
KEY = bytes(range(32))
WRONG_KEY = b"\x07" * 32
POS_MASK = 0x09F8
CELL_M = 5.0


@contextlib.asynccontextmanager
async def vehicle(tmp_path: Path, key: bytes | None) -> AsyncIterator[tuple[Server, MavClient]]:
    port = free_udp_port()
    config = ServeConfig(
        mission_path=write_small_mission(tmp_path),
        speed=4.0,
        base_port=port - SYSID + 1,
        out_dir=tmp_path / "run",
        grace_s=0.1,
        target_starts="airborne",
        signing_key=key,
        local_origin="corner",  # setpoints here are written in the map frame
    )
    async with MavClient.listening(port) as client, running_server(config) as server:
        await client.wait_for("HEARTBEAT")
        yield server, client


def setpoint_msg(mav: Any, north_m: float, east_m: float) -> Any:
    return mav.set_position_target_local_ned_encode(
        0, SYSID, 1, 1, POS_MASK, north_m, east_m, -10.0, 0, 0, 0, 0, 0, 0, 0, 0
    )


def signer(key: bytes, timestamp: int | None = None) -> Any:
    """A companion-side encoder (sysid 2 / 191) signing with ``key``."""
    mav = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=191)
    install_signing(mav, key, unix_s=time.time(), sign_outgoing=True)
    if timestamp is not None:
        mav.signing.timestamp = timestamp
    return mav


def raw_send(client: MavClient, packet: bytes) -> None:
    assert client.transport is not None
    assert client.vehicle is not None
    client.transport.sendto(packet, client.vehicle)


async def settle(ep: Any, datagrams: int) -> None:
    async with asyncio.timeout(2):
        while ep.stats.datagrams < datagrams:  # noqa: ASYNC110
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
async def test_a_signed_vehicle_signs_its_telemetry(tmp_path: Path) -> None:
    async with vehicle(tmp_path, KEY) as (_server, client):
        # From here on the client's parser checks signatures too (so get_signed() means genuine).
        install_signing(client._rx, KEY, unix_s=time.time(), sign_outgoing=False)
        since = client.mark()
        await client.wait_for("LOCAL_POSITION_NED", since=since)
        raw = list(client.messages[since:])
        assert raw
        assert all(m.get_signed() for m in raw), "every packet carries a signature"
        assert all(m.get_link_id() == 0 for m in raw)


@pytest.mark.asyncio
async def test_only_genuine_signed_setpoints_reach_the_vehicle(tmp_path: Path) -> None:
    async with vehicle(tmp_path, KEY) as (server, client):
        ep = server.endpoint(SYSID)
        good = signer(KEY)
        genuine = setpoint_msg(good, 3.5 * CELL_M, 2.5 * CELL_M).pack(good)
        raw_send(client, genuine)
        await settle(ep, ep.stats.datagrams + 1)
        assert ep.stats.accepted_setpoints == 1
        held = ep.setpoint_cells
        before = ep.stats.datagrams
        unsigned = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=191)
        v1 = mavlink1.MAVLink(None, srcSystem=SYSID, srcComponent=191)
        wrong = signer(WRONG_KEY)
        attacks = [
            setpoint_msg(unsigned, 40.0, 40.0).pack(unsigned),
            setpoint_msg(v1, 40.0, 40.0).pack(v1),  # MAVLink 1 can never be signed
            setpoint_msg(wrong, 40.0, 40.0).pack(wrong),
            genuine,  # a replay of the packet accepted above
        ]
        for packet in attacks:
            raw_send(client, packet)
        await settle(ep, before + len(attacks))
        assert ep.stats.signature_rejected == len(attacks)
        assert ep.stats.accepted_setpoints == 1
        assert ep.setpoint_cells == held
        raw_send(client, setpoint_msg(good, 4.5 * CELL_M, 2.5 * CELL_M).pack(good))
        await settle(ep, before + len(attacks) + 1)
        assert ep.stats.accepted_setpoints == 2


@pytest.mark.asyncio
async def test_without_a_key_the_same_unsigned_setpoint_is_accepted(tmp_path: Path) -> None:
    # The control run: proves the attack packets above would have landed.
    async with vehicle(tmp_path, None) as (server, client):
        ep = server.endpoint(SYSID)
        unsigned = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=191)
        raw_send(client, setpoint_msg(unsigned, 40.0, 40.0).pack(unsigned))
        await settle(ep, ep.stats.datagrams + 1)
        assert ep.stats.accepted_setpoints == 1
        assert ep.stats.signature_rejected == 0


@pytest.mark.asyncio
async def test_one_forged_packet_from_the_future_does_not_deafen_the_vehicle(
    tmp_path: Path,
) -> None:
    # T8: stock pymavlink 2.4.50 stores the forged timestamp before checking the hash, after
    # which every genuine packet of the stream counts as a replay.
    async with vehicle(tmp_path, KEY) as (server, client):
        ep = server.endpoint(SYSID)
        good = signer(KEY)
        raw_send(client, setpoint_msg(good, 3.5 * CELL_M, 2.5 * CELL_M).pack(good))
        forger = signer(WRONG_KEY, timestamp=2**48 - 10)
        raw_send(client, setpoint_msg(forger, 40.0, 40.0).pack(forger))
        for k in range(5):
            raw_send(client, setpoint_msg(good, (4.5 + k) * CELL_M, 2.5 * CELL_M).pack(good))
        await settle(ep, 7)
        assert ep.stats.signature_rejected == 1
        assert ep.stats.accepted_setpoints == 6
        assert ep.setpoint_cells == pytest.approx((2.5, 8.5))
        assert good.signing.timestamp > signing_timestamp(time.time()) - 6_000_000
