"""The MAVLink endpoint driven by a pymavlink 'companion' over real UDP sockets (in-process)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import struct
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from sitl_mock_testkit import MavClient, free_udp_port, running_server, write_small_mission

from companion.core.geometry import GlobalPosition
from companion.mavlink_facts import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    Flavour,
    px4_custom_mode,
)
from sitl_mock.serve import ServeConfig, Server

pytestmark = pytest.mark.integration

SYSID = 2
SPEED = 4.0
OFFBOARD = px4_custom_mode(6)
HOLD = px4_custom_mode(4, 3)
POS_MASK = 0x09F8
CELL_M = 5.0


@contextlib.asynccontextmanager
async def vehicle(
    tmp_path: Path, flavour: Flavour = Flavour.PX4, speed: float = SPEED, **kw: object
) -> AsyncIterator[tuple[Server, MavClient]]:
    port = free_udp_port()
    config = ServeConfig(
        mission_path=write_small_mission(tmp_path, **kw),  # type: ignore[arg-type]
        speed=speed,
        flavour=flavour,
        base_port=port - SYSID + 1,
        out_dir=tmp_path / "run",
        grace_s=0.1,
        target_starts="airborne",  # these vehicles only climb to MIS_TAKEOFF_ALT
        # positions here are written in the map frame; test_local_origin covers home (default)
        local_origin="corner",
    )
    async with MavClient.listening(port) as client, running_server(config) as server:
        await client.wait_for("HEARTBEAT")
        yield server, client


def setpoint(client: MavClient, north_m: float, east_m: float, down_m: float, **kw: float) -> None:
    fields = {"frame": 1, "mask": POS_MASK, **kw}
    client.send(
        client.mav.set_position_target_local_ned_encode(
            0,
            SYSID,
            1,
            int(fields["frame"]),
            int(fields["mask"]),
            north_m,
            east_m,
            down_m,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )


async def stream(client: MavClient, seconds: float, *xyz: float, rate_hz: float = 40.0) -> None:
    for _ in range(round(seconds * rate_hz)):
        setpoint(client, *xyz)
        await asyncio.sleep(1.0 / rate_hz)


async def take_off(client: MavClient) -> None:
    assert await client.command(400, 1.0) == 0
    assert await client.command(22, *([math.nan] * 7)) == 0
    await client.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == 2)


@pytest.mark.asyncio
async def test_offboard_needs_a_stream_and_falls_back_to_hold(tmp_path: Path) -> None:
    async with vehicle(tmp_path) as (server, client):
        await take_off(client)
        assert await client.command(176, 129, 6, 0) == 2  # DENIED: no stream yet
        text = await client.wait_for("STATUSTEXT", lambda m: "Offboard" in m.text)
        assert text.severity == 4
        goal = (4.5 * CELL_M, 3.5 * CELL_M, -10.0)
        await stream(client, 0.4, *goal)  # 1.6 s simulated at speed 4
        since = client.mark()
        assert await client.command(176, 129, 6, 0) == 0
        await client.wait_for("HEARTBEAT", lambda m: m.custom_mode == OFFBOARD, since=since)
        await stream(client, 1.0, *goal)
        ep = server.endpoint(SYSID)
        assert ep.autopilot.mode.name == "OFFBOARD"
        # Stop streaming: COM_OF_LOSS_T = 1 s simulated = 0.25 s wall.
        since = client.mark()
        await client.wait_for("STATUSTEXT", lambda m: "lost" in m.text, 2.0, since=since)
        await client.wait_for("HEARTBEAT", lambda m: m.custom_mode == HOLD, 2.0, since=since)
        held = (server.world.vehicles[SYSID].x, server.world.vehicles[SYSID].y)
        await asyncio.sleep(0.3)
        assert (server.world.vehicles[SYSID].x, server.world.vehicles[SYSID].y) == held


@pytest.mark.asyncio
async def test_bad_setpoints_are_rejected_counted_and_the_last_valid_one_kept(
    tmp_path: Path,
) -> None:
    async with vehicle(tmp_path) as (server, client):
        ep = server.endpoint(SYSID)
        good = (3.5 * CELL_M, 2.5 * CELL_M, -10.0)
        setpoint(client, *good)
        await asyncio.sleep(0.1)
        assert ep.stats.accepted_setpoints == 1
        since = client.mark()
        setpoint(client, math.nan, 1.0, -10.0)
        setpoint(client, 1.0, math.inf, -10.0)
        setpoint(client, 1.0, 1.0, -10.0, mask=0x0C3F)  # acceleration only
        setpoint(client, 1.0, 1.0, -10.0, frame=12)  # BODY_FRD
        setpoint(client, 1.0, 1000.0, -10.0)  # East of the 150 m map
        setpoint(client, -0.5, 1.0, -10.0)  # South of it
        setpoint(client, 1.0, 1.0, 5.0)  # underground
        client.send(
            client.mav.set_position_target_local_ned_encode(
                0, 7, 1, 1, POS_MASK, math.nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )  # another vehicle's
        client.send(
            client.mav.set_position_target_global_int_encode(
                0, SYSID, 1, 11, POS_MASK, 0, 0, 10.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )  # terrain frame
        await client.wait_for("STATUSTEXT", lambda m: "non_finite" in m.text, since=since)
        await asyncio.sleep(0.2)
        assert ep.stats.rejected_setpoints_by_reason == {
            "non_finite": 2,
            "unsupported_type_mask": 1,
            "unknown_frame": 2,
            "out_of_map": 2,
            "below_ground": 1,
        }
        assert ep.stats.ignored_other_sysid == 1
        assert ep.stats.accepted_setpoints == 1
        assert ep.setpoint_cells == pytest.approx((2.5, 3.5))
        warnings = [m.text for m in client.messages[since:] if m.get_type() == "STATUSTEXT"]
        assert len(warnings) == 5  # one per reason (rate-limited)
        setpoint(client, math.nan, 1.0, -10.0)
        await asyncio.sleep(0.2)
        assert ep.stats.rejected_setpoints_by_reason["non_finite"] == 3
        # LOCAL_OFFSET_NED is relative to where the vehicle is (cell (2.5, 2.5), on the ground).
        setpoint(client, CELL_M, 2 * CELL_M, -10.0, frame=7)
        await asyncio.sleep(0.2)
        assert ep.setpoint_cells == pytest.approx((4.5, 3.5))
        assert ep.autopilot.setpoint_altitude_m == pytest.approx(10.0)
        assert len([m for m in client.messages[since:] if m.get_type() == "STATUSTEXT"]) == 5


@pytest.mark.asyncio
async def test_obstacle_distance_matches_the_true_map(tmp_path: Path) -> None:
    async with vehicle(tmp_path) as (server, client):
        await take_off(client)
        goal_cells = (12.5, 3.5)  # next to the block at x 15..16, y 2..4
        goal = (goal_cells[1] * CELL_M, goal_cells[0] * CELL_M, -10.0)
        await stream(client, 0.4, *goal)
        assert await client.command(176, 129, 6, 0) == 0
        for _ in range(40):
            await stream(client, 0.1, *goal)
            v = server.world.vehicles[SYSID]
            if math.dist((v.x, v.y), goal_cells) < 1e-6:
                break
        else:
            raise AssertionError("vehicle did not arrive")
        since = client.mark()
        await stream(client, 0.1, *goal)
        msg = await client.wait_for("OBSTACLE_DISTANCE", since=since)
        assert (msg.increment, msg.increment_f, msg.angle_offset, msg.frame) == (5, 5.0, 0.0, 1)
        assert msg.max_distance == 6 * 500
        assert msg.min_distance == 0
        truth = server.world.maps.truth
        for i, cm in enumerate(msg.distances):
            expected = march(truth, goal_cells, i * 5.0, max_cells=6.0)
            if expected is None:
                assert cm == msg.max_distance + 1, f"sector {i}"
            else:
                assert cm == pytest.approx(expected * 500, abs=1.5), f"sector {i}"
        assert msg.distances[18] == 1250  # East: x 12.5 → 15.0 is 2.5 cells of 5 m


@pytest.mark.asyncio
async def test_every_scan_comes_with_a_position_of_the_same_instant(tmp_path: Path) -> None:
    # A companion places a scan's hits at where the vehicle was when it was taken; while the
    # vehicle starts, stops and turns an older sample moved along its velocity can be off by a
    # tenth of a cell, which puts a wall's hits into the free cell before it.
    async with vehicle(tmp_path) as (_server, client):
        await take_off(client)
        # Out of phase with the 10 Hz position stream, as a real sensor driver would be.
        assert await client.command(511, 330, 130_000) == 0
        goal = (3.5 * CELL_M, 12.5 * CELL_M, -10.0)
        await stream(client, 0.4, *goal)
        assert await client.command(176, 129, 6, 0) == 0
        since = client.mark()
        await stream(client, 1.0, *goal)
        window = client.messages[since:]
        scans = [i for i, m in enumerate(window) if m.get_type() == "OBSTACLE_DISTANCE"]
        assert len(scans) >= 3
        moving = 0
        for i in scans:
            before = [m for m in window[:i] if m.get_type() == "LOCAL_POSITION_NED"]
            assert before, "a scan before any position"
            assert before[-1].time_boot_ms == window[i].time_usec // 1000
            same_instant = [m for m in before if m.time_boot_ms == before[-1].time_boot_ms]
            assert len(same_instant) == 1, "a duplicate position sample"
            moving += math.hypot(before[-1].vx, before[-1].vy) > 0.5
        assert moving >= 1  # the check ran while the vehicle was flying


def march(
    truth: object, start: tuple[float, float], bearing_deg: float, max_cells: float
) -> float | None:
    """Independent range check: walk the ray in 1/1000-cell steps."""
    import numpy as np

    grid = np.asarray(truth)
    h, w = grid.shape
    dx, dy = math.sin(math.radians(bearing_deg)), math.cos(math.radians(bearing_deg))
    step = 0.001
    for k in range(1, int(max_cells / step) + 1):
        x, y = start[0] + dx * k * step, start[1] + dy * k * step
        cx, cy = math.floor(x), math.floor(y)
        if not (0 <= cx < w and 0 <= cy < h):
            return None
        if grid[cy, cx]:
            return k * step
    return None


@pytest.mark.asyncio
async def test_adsb_vehicle_reports_the_world_target(tmp_path: Path) -> None:
    async with vehicle(tmp_path) as (server, client):
        msg = await client.wait_for("ADSB_VEHICLE")
        target = server.world.target  # not moving yet: no tracker is airborne
        frame = server.mission.frame()
        expected = frame.ned_to_global(frame.point_to_ned(target.x, target.y, 10.0))
        assert msg.ICAO_address == 0xA1B2C3
        assert msg.callsign == "TARGET"
        assert msg.flags & 0b1111 == 0b1111
        assert msg.lat == round(expected.lat_deg * 1e7)
        assert msg.lon == round(expected.lon_deg * 1e7)
        assert msg.altitude == round(expected.alt_m * 1000)
        back = frame.global_to_ned(GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, msg.altitude / 1e3))
        assert frame.ned_to_point(back) == pytest.approx((10.5, 10.5), abs=1e-3)
        # Once a tracker is airborne the target flies East at 0.5 cells/s = 2.5 m/s.
        await take_off(client)
        await asyncio.sleep(0.5)
        since = client.mark()
        moving = await client.wait_for("ADSB_VEHICLE", since=since)
        assert moving.heading == 9000
        assert moving.hor_velocity == 250
        assert server.world.target.x > 10.5


@pytest.mark.asyncio
async def test_params_timesync_ping_intervals_and_requests(tmp_path: Path) -> None:
    async with vehicle(tmp_path) as (server, client):
        mav = client.mav
        since = client.mark()
        client.send(mav.param_request_read_encode(SYSID, 1, b"MIS_TAKEOFF_ALT", -1))
        value = await client.wait_for("PARAM_VALUE", since=since)
        assert (value.param_id, value.param_value, value.param_type) == ("MIS_TAKEOFF_ALT", 2.5, 9)
        client.send(mav.param_set_encode(SYSID, 1, b"MIS_TAKEOFF_ALT", 4.0, 9))
        await client.wait_for("PARAM_VALUE", lambda m: m.param_value == 4.0, since=since)
        assert server.endpoint(SYSID).autopilot.params["MIS_TAKEOFF_ALT"] == 4.0
        await asyncio.sleep(0.1)  # PX4 broadcasts the changed parameter once more
        since = client.mark()
        client.send(mav.param_request_list_encode(SYSID, 1))
        await asyncio.sleep(0.2)
        values = [m for m in client.messages[since:] if m.get_type() == "PARAM_VALUE"]
        assert [m.param_index for m in values] == list(range(values[0].param_count))
        client.send(mav.param_request_read_encode(SYSID, 1, b"", 1))
        await client.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T", since=since)

        client.send(mav.timesync_encode(0, 123456789))
        sync = await client.wait_for("TIMESYNC", lambda m: m.ts1 == 123456789)
        assert sync.tc1 > 0
        client.send(mav.ping_encode(42, 7, 0, 0))
        pong = await client.wait_for("PING", lambda m: m.time_usec == 42)
        assert (pong.seq, pong.target_system, pong.target_component) == (7, 2, 191)

        assert await client.command(512, 242) == 0
        await client.wait_for("HOME_POSITION")
        assert await client.command(512, 148) == 0
        await client.wait_for("AUTOPILOT_VERSION")
        assert await client.command(520, 1) == 0
        assert await client.command(512, 9999) == 3
        assert await client.command(31337) == 3
        assert await client.command(511, 33, 20_000) == 0  # GLOBAL_POSITION_INT at 50 Hz
        await asyncio.sleep(0.2)
        since = client.mark()
        await asyncio.sleep(1.0)
        n = sum(1 for m in client.messages[since:] if m.get_type() == "GLOBAL_POSITION_INT")
        assert 35 <= n <= 55
        assert await client.command(511, 33, -1) == 0
        await asyncio.sleep(0.1)
        since = client.mark()
        await asyncio.sleep(0.4)
        assert not [m for m in client.messages[since:] if m.get_type() == "GLOBAL_POSITION_INT"]
        # COMMAND_INT goes through the same table.
        since = client.mark()
        client.send(mav.command_int_encode(SYSID, 1, 0, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0))
        ack = await client.wait_for("COMMAND_ACK", lambda m: m.command == 400, since=since)
        assert ack.result == 0
        # Commands for another system are ignored.
        before = server.endpoint(SYSID).stats.ignored_other_sysid
        client.send(mav.command_long_encode(9, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))
        await asyncio.sleep(0.1)
        assert server.endpoint(SYSID).stats.ignored_other_sysid == before + 1
        assert server.endpoint(SYSID).autopilot.armed


@pytest.mark.asyncio
async def test_global_setpoints_fly_the_vehicle(tmp_path: Path) -> None:
    async with vehicle(tmp_path, flavour=Flavour.ARDUPILOT, speed=8.0) as (server, client):
        assert await client.command(176, 1, 4) == 0  # GUIDED
        assert await client.command(400, 1) == 0
        assert await client.command(22, 0, 0, 0, 0, 0, 0, 5.0) == 0
        await client.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == 2)
        frame = server.mission.frame()
        goal = frame.ned_to_global(frame.point_to_ned(4.5, 6.5, 0.0))
        # One GUIDED target is enough on ArduPilot; relative-altitude frame 6.
        client.send(
            client.mav.set_position_target_global_int_encode(
                0,
                SYSID,
                1,
                6,
                POS_MASK,
                round(goal.lat_deg * 1e7),
                round(goal.lon_deg * 1e7),
                7.0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        )
        # arrived and stopped there: a sample taken while it still brakes into the goal (a
        # loaded box samples sparsely) has it inside 0.1 m but not yet at rest
        await client.wait_for(
            "LOCAL_POSITION_NED",
            lambda m: (
                abs(m.x - 6.5 * CELL_M) < 0.1
                and abs(m.y - 4.5 * CELL_M) < 0.1
                and abs(m.z + 7.0) < 0.05
                and abs(m.vx) < 0.01
                and abs(m.vy) < 0.01
            ),
            timeout_s=6.0,
        )
        v = server.world.vehicles[SYSID]
        assert (v.x, v.y) == pytest.approx((4.5, 6.5), abs=0.02)


@pytest.mark.asyncio
async def test_collision_crashes_the_vehicle_and_is_logged(tmp_path: Path) -> None:
    async with vehicle(tmp_path, speed=8.0) as (server, client):
        await take_off(client)
        goal = (3.5 * CELL_M, 20.5 * CELL_M, -10.0)  # East along y 3.5 through the x=15 block
        await stream(client, 0.2, *goal)
        assert await client.command(176, 129, 6, 0) == 0
        since = client.mark()
        for _ in range(60):
            await stream(client, 0.1, *goal)
            if server.world.vehicles[SYSID].crashed:
                break
        text = await client.wait_for("STATUSTEXT", lambda m: "Collision" in m.text, since=since)
        assert text.severity == 2
        await client.wait_for("HEARTBEAT", lambda m: not m.base_mode & 128, since=since)
        await client.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == 1, since=since)
        v = server.world.vehicles[SYSID]
        assert v.x == pytest.approx(15.0)
        assert await client.command(400, 1) == 2
    lines = [json.loads(s) for s in (tmp_path / "run" / "truth.jsonl").read_text().splitlines()]
    events = [e for line in lines if line["type"] == "snapshot" for e in line["events"]]
    assert [(e["kind"], e["sysid"]) for e in events] == [("collision", 2)]
    assert lines[-1]["type"] == "summary"
    assert lines[-1]["vehicles"]["2"]["collisions"] == 1
    steps = [line["step"] for line in lines if line["type"] == "snapshot"]
    assert steps == list(range(len(steps)))


@pytest.mark.asyncio
async def test_px4_param_set_of_the_wrong_type_is_refused_without_param_value(
    tmp_path: Path,
) -> None:
    async with vehicle(tmp_path) as (server, client):
        mav = client.mav
        since = client.mark()
        client.send(mav.param_request_read_encode(SYSID, 1, b"SYS_FAILURE_EN", -1))
        value = await client.wait_for("PARAM_VALUE", since=since)
        assert value.param_type == MAV_PARAM_TYPE_INT32
        since = client.mark()
        client.send(mav.param_set_encode(SYSID, 1, b"SYS_FAILURE_EN", 1.0, MAV_PARAM_TYPE_REAL32))
        text = await client.wait_for("STATUSTEXT", lambda m: "mismatch" in m.text, since=since)
        assert text.text == "[pm] param types mismatch param: SYS_FAILURE_EN"
        await asyncio.sleep(0.2)
        assert not [m for m in client.messages[since:] if m.get_type() == "PARAM_VALUE"]
        assert server.endpoint(SYSID).autopilot.params["SYS_FAILURE_EN"] == 0
        one = struct.unpack("<f", struct.pack("<i", 1))[0]
        since = client.mark()
        client.send(mav.param_set_encode(SYSID, 1, b"SYS_FAILURE_EN", one, MAV_PARAM_TYPE_INT32))
        echo = await client.wait_for("PARAM_VALUE", since=since)
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 1
        assert server.endpoint(SYSID).autopilot.params["SYS_FAILURE_EN"] == 1


@pytest.mark.asyncio
async def test_mission_upload_and_download_over_the_wire(tmp_path: Path) -> None:
    async with vehicle(tmp_path) as (server, client):
        mav = client.mav
        since = client.mark()
        client.send(mav.mission_count_encode(SYSID, 1, 2, 0))
        for seq in range(2):
            request = await client.wait_for(
                "MISSION_REQUEST_INT", lambda m, s=seq: m.seq == s, since=since
            )
            assert request.mission_type == 0
            client.send(
                mav.mission_item_int_encode(
                    SYSID,
                    1,
                    seq,
                    6,
                    16,
                    0,
                    1,
                    0,
                    1.0,
                    0,
                    math.nan,
                    473977000 + seq,
                    85456000,
                    10.0,
                    0,
                )
            )
        ack = await client.wait_for("MISSION_ACK", since=since)
        assert ack.type == 0
        since = client.mark()
        client.send(mav.mission_request_list_encode(SYSID, 1, 0))
        count = await client.wait_for("MISSION_COUNT", since=since)
        assert count.count == 2
        client.send(mav.mission_request_int_encode(SYSID, 1, 1, 0))
        item = await client.wait_for("MISSION_ITEM_INT", since=since)
        assert (item.seq, item.x, item.command) == (1, 473977001, 16)
        current = await client.wait_for("MISSION_CURRENT", lambda m: m.total == 2, since=since)
        assert current.seq == 0
        assert len(server.endpoint(SYSID).missions.plans[0]) == 2


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("origin", "expected_ned"),
    [
        pytest.param("corner", (2.5 * CELL_M, 2.5 * CELL_M), id="corner"),
        pytest.param("home", (0.0, 0.0), id="home"),
    ],
)
async def test_local_origin(tmp_path: Path, origin: str, expected_ned: tuple[float, float]) -> None:
    port = free_udp_port()
    config = ServeConfig(
        mission_path=write_small_mission(tmp_path),
        speed=SPEED,
        base_port=port - SYSID + 1,
        out_dir=tmp_path / "run",
        grace_s=0.1,
        local_origin=origin,  # type: ignore[arg-type]
    )
    async with MavClient.listening(port) as client, running_server(config) as server:
        await client.wait_for("HEARTBEAT")
        local = await client.wait_for("LOCAL_POSITION_NED")
        assert (local.x, local.y) == pytest.approx(expected_ned, abs=1e-3)
        home = await client.wait_for("HOME_POSITION")
        assert (home.x, home.y) == pytest.approx(expected_ned, abs=1e-3)
        assert await client.command(512, 49) == 0  # GPS_GLOBAL_ORIGIN
        gps_origin = await client.wait_for("GPS_GLOBAL_ORIGIN")
        frame = server.world.mission.frame()
        at_origin = frame.ned_to_global(server.endpoint(SYSID).telemetry.local_origin)
        assert gps_origin.latitude == round(at_origin.lat_deg * 1e7)
        # A LOCAL_NED setpoint is in the same frame as LOCAL_POSITION_NED.
        setpoint(client, expected_ned[0] + CELL_M, expected_ned[1], -10.0)
        await asyncio.sleep(0.2)
        assert server.endpoint(SYSID).setpoint_cells == pytest.approx((2.5, 3.5))
