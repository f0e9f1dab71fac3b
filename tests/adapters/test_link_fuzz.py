"""docs/architecture.md §9 (T10) at the companion's own MAVLink port: 20 000 hostile datagrams
while it streams setpoints. It survives, counts what it drops, and never sends a bad setpoint.

The matrix's full dose (10^5 of each kind, with RSS and loop-lag figures) is
``tools/bench_fuzz.py``'s default; this test checks the behaviour on every kind of input, so a
fifth of the dose is enough and keeps CI short."""

from __future__ import annotations

import asyncio
import math
import random
from collections.abc import Callable
from typing import Any

import pytest

from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.protocol.setpoint import WaypointFollower
from sitl_mock.hostile import mutated, random_bytes, valid_crc_frame
from tests.adapters.fake_autopilot import FakeAutopilot

pytestmark = pytest.mark.integration

SYSID = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))
DATAGRAMS = 20_000
#: Datagrams per burst before yielding to the link: the socket buffer never overflows.
BURST = 50


@pytest.mark.asyncio
async def test_hostile_datagrams_never_crash_the_link_nor_reach_the_wire() -> None:
    rng = random.Random(20261212)
    async with MavlinkLink(
        "udpin:127.0.0.1:0", SYSID, frame=FRAME, heartbeat_period_s=0.1, link_timeout_s=5.0
    ) as link:
        fake = FakeAutopilot(sysid=SYSID, companion_port=link.local_address[1])
        async with fake:
            await link.wait_heartbeat(3)
            fake.send(fake.mav.local_position_ned_encode(0, 12.5, 12.5, -10.0, 0, 0, 0))
            follower = WaypointFollower(FRAME, 10.0)
            follower.set_waypoints([(5.5, 5.5), (12.5, 7.5)])
            good = [
                fake.mav.local_position_ned_encode(0, 12.5, 12.5, -10.0, 0, 0, 0).pack(fake.mav),
                fake.heartbeat().pack(fake.mav),
                fake.mav.adsb_vehicle_encode(
                    1, 470000000, 80000000, 0, 20000, 0, 0, 0, b"TARGET", 0, 1, 0x1F, 0
                ).pack(fake.mav),
            ]
            makers: list[Callable[[int], bytes]] = [
                lambda _i: random_bytes(rng),
                lambda _i: mutated(rng, rng.choice(good)),
                lambda i: valid_crc_frame(rng, i),
            ]
            async with SetpointStreamer(link, follower, rate_hz=50.0) as streamer:
                start = link.received_chunks
                for i in range(DATAGRAMS):
                    fake.send_raw(makers[i % 3](i))
                    if i % BURST == BURST - 1:
                        # let the link catch up (heartbeats from the fake count too)
                        async with asyncio.timeout(10):
                            while link.received_chunks - start < i + 1:  # noqa: ASYNC110
                                await asyncio.sleep(0)
                await asyncio.sleep(0.3)
                assert streamer.sent > 0
                # every hostile datagram was taken in (none lost to a full socket buffer)
                assert link.received_chunks - start >= DATAGRAMS
            # still listening, and still folding good telemetry afterwards
            fake.send(fake.mav.local_position_ned_encode(0, 22.5, 17.5, -10.0, 0, 0, 0))
            async with asyncio.timeout(3):
                while (p := link.state.position_ned) is None or p.north_m != 22.5:  # noqa: ASYNC110
                    await asyncio.sleep(0.01)
            assert link.state.link_alive
    assert link.drops["handler_error"] == 0
    assert link.drops["parser_error"] == 0
    dropped = sum(n for reason, n in link.drops.items() if not reason.startswith("send"))
    assert dropped > DATAGRAMS // 3  # garbage and bad CRCs at least
    setpoints: list[Any] = [r.msg for r in fake.of_type("SET_POSITION_TARGET_LOCAL_NED")]
    assert setpoints
    for sp in setpoints:
        assert all(math.isfinite(v) for v in (sp.x, sp.y, sp.z)), sp
        assert FRAME.contains_ned(LocalNED(sp.x, sp.y, sp.z)), sp
