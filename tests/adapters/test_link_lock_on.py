"""The link locks onto the autopilot it first heard: spoofers on other UDP ports, over loopback.

The attacks of an unsigned link: a spoofer that speaks with the autopilot's own ids from another
port (to take the mode away, or to divert the companion's replies), and a second pilot sending
setpoints to our vehicle. Each sends N packets; the counter of its drop reason must be N.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest
import pytest_asyncio

from companion.adapters.mavlink_link import MavlinkLink
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from companion.protocol.source_lock import ForeignSetpoint
from tests.adapters.fake_autopilot import FakeAutopilot

pytestmark = pytest.mark.integration

SYSID = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))
OFFBOARD = custom_mode_for(Flavour.PX4, FlightMode.OFFBOARD)
HOLD = custom_mode_for(Flavour.PX4, FlightMode.HOLD)
SPOOFED = 20


@pytest_asyncio.fixture
async def link(tmp_path: Path) -> AsyncIterator[MavlinkLink]:
    async with MavlinkLink(
        "udpin:127.0.0.1:0", SYSID, frame=FRAME, heartbeat_period_s=0.1, link_timeout_s=2.0
    ) as lnk:
        yield lnk


@pytest_asyncio.fixture
async def vehicle(link: MavlinkLink) -> AsyncIterator[FakeAutopilot]:
    """The genuine autopilot, in OFFBOARD, heard first."""
    async with FakeAutopilot(
        sysid=SYSID, companion_port=link.local_address[1], custom_mode=OFFBOARD
    ) as fake:
        await link.wait_heartbeat(2)
        yield fake


@pytest_asyncio.fixture
async def spoofer(link: MavlinkLink) -> AsyncIterator[FakeAutopilot]:
    """A spoofer with the autopilot's own ids on another port, claiming the vehicle is in Hold."""
    async with FakeAutopilot(
        sysid=SYSID,
        companion_port=link.local_address[1],
        custom_mode=HOLD,
        heartbeats_enabled=False,
    ) as fake:
        yield fake


def _dropped(link: MavlinkLink) -> dict[str, int]:
    """What the link dropped on receive (a heartbeat of ours before the vehicle spoke aside)."""
    return {k: v for k, v in link.drops.items() if k != "send_no_peer"}


async def _until(predicate: Callable[[], bool], timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not predicate():  # noqa: ASYNC110  # the conditions live in counters
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
async def test_spoofed_heartbeats_from_another_port_do_not_take_the_mode_away(
    link: MavlinkLink, vehicle: FakeAutopilot, spoofer: FakeAutopilot
) -> None:
    for _ in range(SPOOFED):
        spoofer.send(spoofer.heartbeat())
    await _until(lambda: link.drops["foreign_source"] == SPOOFED)
    await asyncio.sleep(0.3)  # the genuine heartbeats go on meanwhile
    assert link.state.mode_name == "OFFBOARD"
    assert link.state.link_alive
    assert _dropped(link) == {"foreign_source": SPOOFED}
    assert link.locked_address == vehicle.transport.local_address  # type: ignore[union-attr]


@pytest.mark.asyncio
async def test_spoofed_packets_from_another_port_do_not_divert_the_replies(
    link: MavlinkLink, vehicle: FakeAutopilot, spoofer: FakeAutopilot
) -> None:
    for _ in range(SPOOFED):
        spoofer.send(spoofer.heartbeat())
        spoofer.send(spoofer.mav.local_position_ned_encode(0, 1.0, 2.0, -20.0, 0, 0, 0))
    await _until(lambda: link.drops["foreign_source"] == 2 * SPOOFED)
    before = len(vehicle.of_type("SET_POSITION_TARGET_LOCAL_NED"))
    for _ in range(10):
        assert link.send_position_target(LocalNED(5.0, 5.0, -20.0))
    await _until(lambda: len(vehicle.of_type("SET_POSITION_TARGET_LOCAL_NED")) == before + 10)
    await asyncio.sleep(0.3)  # long enough for a few of our heartbeats as well
    assert spoofer.received == []
    assert link.state.position_ned is None  # the spoofed telemetry moved nothing either
    assert _dropped(link) == {"foreign_source": 2 * SPOOFED}


@pytest.mark.asyncio
async def test_a_second_setpoint_source_is_reported_once_and_counted(
    link: MavlinkLink, vehicle: FakeAutopilot
) -> None:
    gcs = FakeAutopilot(sysid=255, companion_port=link.local_address[1], heartbeats_enabled=False)
    gcs.mav.srcComponent = 190
    async with gcs:
        for k in range(SPOOFED):
            gcs.send(
                gcs.mav.set_position_target_local_ned_encode(
                    k, SYSID, 1, 1, 0b110111111000, 50.0, 0, -20.0, 0, 0, 0, 0, 0, 0, 0, 0
                )
            )
        await _until(lambda: link.drops["foreign_setpoint"] == SPOOFED)
        events = link.events()
        async with asyncio.timeout(2):
            event = await anext(events)
            while not isinstance(event, ForeignSetpoint):
                event = await anext(events)
        assert event.address == gcs.transport.local_address  # type: ignore[union-attr]
    assert (event.sysid, event.compid, event.kind) == (255, 190, "SET_POSITION_TARGET_LOCAL_NED")
    assert "another setpoint source: sysid 255 compid 190" in event.describe()
    assert _dropped(link) == {"foreign_setpoint": SPOOFED}
    assert gcs.received == []  # and it never hears from us
