"""MavlinkLink against a fake pymavlink autopilot over real loopback UDP."""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
import pytest_asyncio
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.errors import CommandRejected, LinkTimeout
from companion.mavlink_facts import Flavour
from companion.protocol.mavlink_session import LinkStatusChanged
from companion.protocol.sensing import ObstacleScan, TargetSighting
from companion.protocol.setpoint import WaypointFollower
from tests.adapters.fake_autopilot import CommandPolicy, FakeAutopilot

pytestmark = pytest.mark.integration

SYSID = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))


@pytest_asyncio.fixture
async def link(tmp_path: Path) -> AsyncIterator[MavlinkLink]:
    async with MavlinkLink(
        "udpin:127.0.0.1:0",
        SYSID,
        frame=FRAME,
        tlog_path=tmp_path / "uav.tlog",
        heartbeat_period_s=0.1,
        link_timeout_s=0.6,
    ) as lnk:
        yield lnk


def _fake(link: MavlinkLink, **kw: object) -> FakeAutopilot:
    return FakeAutopilot(sysid=SYSID, companion_port=link.local_address[1], **kw)  # type: ignore[arg-type]


async def _until(predicate: object, timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        # polling on purpose: the conditions live in the fake and in counters, not in events
        while not predicate():  # type: ignore[operator]  # noqa: ASYNC110
            await asyncio.sleep(0.01)


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("autopilot", "flavour", "custom_mode", "mode"),
    [
        pytest.param(mavlink.MAV_AUTOPILOT_PX4, Flavour.PX4, 393216, "OFFBOARD", id="px4"),
        pytest.param(
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, Flavour.ARDUPILOT, 4, "GUIDED", id="ardupilot"
        ),
    ],
)
async def test_heartbeats_both_ways_and_flavour(
    link: MavlinkLink, autopilot: int, flavour: Flavour, custom_mode: int, mode: str
) -> None:
    async with _fake(link, autopilot=autopilot, custom_mode=custom_mode) as fake:
        state = await link.wait_heartbeat(timeout_s=2)
        assert state.flavour is flavour
        assert state.mode_name == mode
        assert state.link_alive
        await _until(lambda: fake.of_type("HEARTBEAT"))
        hb = fake.of_type("HEARTBEAT")[0].msg
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (SYSID, 191)
        assert (hb.type, hb.autopilot) == (18, 8)


@pytest.mark.asyncio
async def test_wait_heartbeat_times_out(link: MavlinkLink) -> None:
    with pytest.raises(LinkTimeout):
        await link.wait_heartbeat(timeout_s=0.2)


@pytest.mark.asyncio
async def test_command_accepted_first_time(link: MavlinkLink) -> None:
    async with _fake(link):
        await link.wait_heartbeat(2)
        done = await link.arm()
        assert done.attempts == 1
        done = await link.set_message_interval(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10)
        assert done.result == mavlink.MAV_RESULT_ACCEPTED


@pytest.mark.asyncio
async def test_command_retries_with_confirmation(link: MavlinkLink) -> None:
    policies = {400: CommandPolicy(ignore_first=2)}
    async with _fake(link, policies=policies) as fake:
        await link.wait_heartbeat(2)
        done = await link.command_long(400, [1.0], timeout_s=0.1, retries=3)
        assert done.attempts == 3
        sent = [r.msg.confirmation for r in fake.of_type("COMMAND_LONG")]
        assert sent == [0, 1, 2]


@pytest.mark.asyncio
async def test_command_timeout_raises_link_timeout(link: MavlinkLink) -> None:
    async with _fake(link, policies={400: CommandPolicy(silent=True)}) as fake:
        await link.wait_heartbeat(2)
        with pytest.raises(LinkTimeout) as info:
            await link.command_long(400, [1.0], timeout_s=0.05, retries=2)
        assert "3 attempts" in info.value.operation
        await asyncio.sleep(0.05)
        assert len(fake.of_type("COMMAND_LONG")) == 3


@pytest.mark.asyncio
async def test_command_rejected_carries_result(link: MavlinkLink) -> None:
    async with _fake(link, policies={176: CommandPolicy(result=mavlink.MAV_RESULT_DENIED)}):
        await link.wait_heartbeat(2)
        with pytest.raises(CommandRejected) as info:
            await link.command_long(176, [1, 6, 0], timeout_s=0.2, retries=1)
        assert info.value.command == 176
        assert info.value.result == mavlink.MAV_RESULT_DENIED
        assert "DENIED" in info.value.reason


@pytest.mark.asyncio
async def test_in_progress_ack_then_final(link: MavlinkLink) -> None:
    async with _fake(link, policies={22: CommandPolicy(in_progress_first=True)}):
        await link.wait_heartbeat(2)
        done = await link.takeoff(10.0)
        assert done.result == mavlink.MAV_RESULT_ACCEPTED


@pytest.mark.asyncio
async def test_link_loss_and_recovery(link: MavlinkLink) -> None:
    events: list[LinkStatusChanged] = []

    async def collect() -> None:
        async for ev in link.events():
            if isinstance(ev, LinkStatusChanged):
                events.append(ev)

    async with _fake(link, heartbeat_period_s=0.1) as fake, asyncio.TaskGroup() as tg:
        task = tg.create_task(collect())
        await link.wait_heartbeat(2)
        fake.heartbeats_enabled = False
        await _until(lambda: not link.state.link_alive, 2.0)
        fake.heartbeats_enabled = True
        await _until(lambda: link.state.link_alive, 2.0)
        await _until(lambda: len(events) >= 3, 1.0)
        task.cancel()
    assert [e.alive for e in events[:3]] == [True, False, True]


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("speed", "min_hz"), [pytest.param(1.0, 10.0, id="x1"), pytest.param(4.0, 40.0, id="x4")]
)
async def test_streamer_rate_at_the_fake(link: MavlinkLink, speed: float, min_hz: float) -> None:
    follower = WaypointFollower(FRAME, altitude_m=20.0)
    follower.set_waypoints([(3.5, 4.5)])
    async with _fake(link) as fake:
        await link.wait_heartbeat(2)
        async with SetpointStreamer(link, follower, rate_hz=12.0, speed=speed):
            await asyncio.sleep(1.0)
    got = fake.of_type("SET_POSITION_TARGET_LOCAL_NED")
    span = got[-1].time_s - got[0].time_s
    rate = (len(got) - 1) / span
    assert rate >= min_hz
    msg = got[-1].msg
    assert (msg.target_system, msg.target_component, msg.coordinate_frame) == (SYSID, 1, 1)
    assert msg.type_mask == 0x0DF8
    assert (msg.x, msg.y, msg.z) == pytest.approx((4.5 * 5, 3.5 * 5, -20.0))


def _local_position(fake: FakeAutopilot, north: float, east: float) -> None:
    fake.send(fake.mav.local_position_ned_encode(0, north, east, -20.0, 0, 0, 0))


@pytest.mark.asyncio
async def test_setpoint_guard_never_puts_garbage_on_the_wire(link: MavlinkLink) -> None:
    follower = WaypointFollower(FRAME, altitude_m=20.0)
    async with _fake(link) as fake:
        await link.wait_heartbeat(2)
        _local_position(fake, 12.0, 12.0)
        await _until(lambda: link.state.position_ned is not None)
        follower.set_waypoints([(math.nan, 1.0), (500.0, 2.0), (2.5, 2.5), (-1.0, 3.0)])
        async with SetpointStreamer(link, follower, rate_hz=50.0) as streamer:
            await asyncio.sleep(0.3)
            # the link itself also refuses a direct bad send
            assert not link.send_position_target(LocalNED(math.inf, 0.0, -20.0))
            assert not link.send_position_target(LocalNED(-5.0, 0.0, -20.0))
        # NaN and x=500 are dropped; (2.5, 2.5) is reached at once, then (-1, 3) is dropped
        assert streamer.dropped_invalid == 3
    sent = fake.of_type("SET_POSITION_TARGET_LOCAL_NED")
    assert sent
    for r in sent:
        ned = LocalNED(r.msg.x, r.msg.y, r.msg.z)
        assert FRAME.contains_ned(ned)
    assert link.drops["setpoint_refused"] == 2


@pytest.mark.asyncio
async def test_malformed_input_is_counted_and_dropped(link: MavlinkLink) -> None:
    async with _fake(link) as fake:
        await link.wait_heartbeat(2)
        good = fake.heartbeat().pack(fake.mav)
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        fake.send_raw(bytes(bad_crc))
        fake.send_raw(b"\x00garbage bytes")
        fake.send_raw(good[:7])  # truncated datagram
        other = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
        fake.send_raw(other.heartbeat_encode(2, 3, 1, 0, 3).pack(other))
        fake.send(fake.mav.local_position_ned_encode(0, math.nan, 0, 0, 0, 0, 0))
        await _until(lambda: link.drops["non_finite"] == 1)
        assert link.drops["bad_crc"] == 1
        assert link.drops["bad_prefix"] >= 1
        assert link.drops["truncated"] == 1
        assert link.drops["wrong_sysid"] == 1
        assert link.state.position_ned is None
        assert link.state.flavour is Flavour.PX4  # sysid 7's ArduPilot heartbeat ignored


@pytest.mark.asyncio
async def test_sensing_events_from_obstacle_distance_and_adsb(link: MavlinkLink) -> None:
    async with _fake(link) as fake:
        await link.wait_heartbeat(2)
        _local_position(fake, 2.5 * 5, 2.5 * 5)  # cell (2, 2) centre
        await _until(lambda: link.state.position_ned is not None)
        distances = [600] * 72  # max_distance 500 -> 600 = nothing there
        distances[18] = 500  # East (90°): 5 m = 1 cell -> obstacle cell (3, 2)
        fake.send(fake.mav.obstacle_distance_encode(0, 0, distances, 5, 10, 500, 0.0, 0.0, 1))
        target = FRAME.ned_to_global(LocalNED(7.5 * 5, 10.5 * 5, -20.0))
        fake.send(
            fake.mav.adsb_vehicle_encode(
                0xABC,
                int(target.lat_deg * 1e7),
                int(target.lon_deg * 1e7),
                1,
                int(target.alt_m * 1000),
                9000,
                500,
                0,
                b"TARGET",
                14,
                1,
                0x1F,
                0,
            )
        )
        scans: list[ObstacleScan] = []
        sightings: list[TargetSighting] = []
        async with asyncio.timeout(2):
            async for event in link.events():
                if isinstance(event, ObstacleScan):
                    scans.append(event)
                elif isinstance(event, TargetSighting):
                    sightings.append(event)
                if scans and sightings:
                    break
    assert scans[0].cells == frozenset({(3, 2)})
    assert sightings[0].cell == (10, 7)
    assert sightings[0].velocity_ned is not None
    assert sightings[0].velocity_ned.east_m_s == pytest.approx(5.0)
    assert link.latest_sighting == sightings[0]


@pytest.mark.asyncio
async def test_tlog_replays_both_directions(tmp_path: Path) -> None:
    path = tmp_path / "run" / "uav2.tlog"
    follower = WaypointFollower(FRAME, altitude_m=20.0)
    follower.set_waypoints([(1.5, 1.5)])
    async with (
        MavlinkLink(
            "udpin:127.0.0.1:0", SYSID, frame=FRAME, tlog_path=path, heartbeat_period_s=0.1
        ) as link,
        _fake(link) as fake,
    ):
        await link.wait_heartbeat(2)
        async with SetpointStreamer(link, follower):
            await asyncio.sleep(0.3)
        await link.arm()
        _local_position(fake, 1.0, 1.0)
        await asyncio.sleep(0.05)
    log = mavutil.mavlink_connection(str(path))
    seen: dict[tuple[str, int, int], set[int]] = {}
    try:
        while (msg := log.recv_match()) is not None:
            key = (msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent())
            seen.setdefault(key, set()).add(msg._link)
    finally:
        log.close()  # an unclosed replay surfaces as a ResourceWarning in a later test
    assert seen[("HEARTBEAT", SYSID, 1)] == {0}  # the vehicle's, direction "from vehicle"
    assert seen[("HEARTBEAT", SYSID, 191)] == {1}  # ours
    assert seen[("SET_POSITION_TARGET_LOCAL_NED", SYSID, 191)] == {1}
    assert ("COMMAND_ACK", SYSID, 1) in seen
    assert ("COMMAND_LONG", SYSID, 191) in seen
    assert ("LOCAL_POSITION_NED", SYSID, 1) in seen


@pytest.mark.asyncio
async def test_tcp_transport_against_a_stream_autopilot() -> None:
    vehicle = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=1)
    parser = mavlink.MAVLink(None)
    got: list[str] = []

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        for _ in range(3):
            hb = vehicle.heartbeat_encode(2, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4, 3)
            writer.write(hb.pack(vehicle))
            vehicle.seq += 1
            await writer.drain()
            data = await reader.read(4096)
            got.extend(m.get_type() for m in parser.parse_buffer(data) or [])
            await asyncio.sleep(0.05)
        writer.close()  # the autopilot hangs up: the link must notice

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    async with server, MavlinkLink(f"tcp:127.0.0.1:{port}", SYSID, heartbeat_period_s=0.05) as link:
        state = await link.wait_heartbeat(2)
        assert state.flavour is Flavour.ARDUPILOT
        events = link.events()
        async with asyncio.timeout(3):
            while (event := await anext(events)) != LinkStatusChanged(False, event.time_s):
                pass
        assert not link.state.link_alive
    assert "HEARTBEAT" in got
