"""MAVSDK's own examples against the mock: the same MAVSDK calls in the same order, on mavsdk 4.

Each test is one example of mavlink/MAVSDK-Python's ``examples/`` folder, written against the
native 4.x API (the calls map one to one onto the legacy ``System()`` API the examples use),
flown on the bundled mission ``single`` (sysid 1, PX4 SITL's default home) at ``SPEED`` times
real time, so the examples' sleeps are divided by ``SPEED``, with the local NED origin at home
(``--local-origin home``, as on PX4 SITL). After the example's own calls each
test checks what the example only prints. ArduPilot runs the examples that apply to ArduCopter,
or their ArduPilot equivalent (take off in GUIDED before velocity control; a mission with a
home item 0 and a take-off item).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.failure import FailureAsync
from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
from mavsdk.asyncio.plugins.geofence import GeofenceAsync
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.asyncio.plugins.transponder import TransponderAsync
from mavsdk.asyncio.system import System
from mavsdk.plugins.action import OrbitYawBehavior
from mavsdk.plugins.failure import FailureType, FailureUnit
from mavsdk.plugins.follow_me import Config, TargetLocation
from mavsdk.plugins.geofence import (
    Circle,
    FenceType,
    GeofenceData,
    GeofenceError,
    GeofenceResult,
    Point,
    Polygon,
)
from mavsdk.plugins.mission import MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionItem as RawMissionItem
from mavsdk.plugins.offboard import PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw
from mavsdk.plugins.telemetry import FixType, FlightMode, HomePosition, LandedState
from sitl_mock_testkit import (
    MAVSDK_ARDUPILOT_EXAMPLES,
    MAVSDK_EXAMPLES,
    MAVSDK_EXAMPLES_SPEED,
    free_udp_port,
    mavsdk_example_config,
    running_server,
)

from companion.mavlink_facts import MAV_FRAME_GLOBAL_INT, MAV_MISSION_TYPE_FENCE, Flavour
from sitl_mock.decoys import DEFAULT_TARGET_ICAO as TARGET_ICAO
from sitl_mock.serve import Server

pytestmark = pytest.mark.integration

SPEED = MAVSDK_EXAMPLES_SPEED
#: MAVSDK streams offboard/guided setpoints at 20 Hz of *wall* time, which at ``SPEED`` times
#: real time is 2 Hz of simulated time: PX4's 1 s ``COM_OF_LOSS_T`` would then be 0.1 s of wall
#: time, which a loaded machine misses. As on an accelerated PX4/ArduPilot SITL, the setpoint
#: loss timeouts are scaled by ``SPEED``, so they stay what the examples expect in wall time.
SETPOINT_LOSS_PARAMS: dict[Flavour, tuple[tuple[str, float], ...]] = {
    Flavour.PX4: (("COM_OF_LOSS_T", 1.0 * SPEED),),
    Flavour.ARDUPILOT: (("GUID_TIMEOUT", 3.0 * SPEED),),
}
SYSID = 1
#: Where the examples fly (the coordinates are the examples' own).
GOTO = (47.397606, 8.543060)
MISSION_POINTS = [
    (47.398039859999997, 8.5455725400000002),
    (47.398036222362471, 8.5450146439425509),
    (47.397825620791885, 8.5450092830163271),
]
ORBIT_CENTRE = (47.398036222362471, 8.5450146439425509)
METRES_PER_DEG_LAT = 111_195.0


@dataclass
class Flight:
    """One vehicle of a running mock, and MAVSDK's plugins on it."""

    server: Server
    tel: TelemetryAsync
    act: ActionAsync
    off: OffboardAsync
    mission: MissionAsync
    mission_raw: MissionRawAsync
    geofence: GeofenceAsync
    param: ParamAsync
    transponder: TransponderAsync
    info: InfoAsync
    #: created on first use: on ArduPilot their start-up parameter reads would time out
    system: System

    @functools.cached_property
    def failure(self) -> FailureAsync:
        return FailureAsync(self.system)

    @functools.cached_property
    def follow_me(self) -> FollowMeAsync:
        return FollowMeAsync(self.system)

    @property
    def flavour(self) -> Flavour:
        return self.server.config.flavour

    async def sleep(self, example_s: float) -> None:
        """One of the example's ``asyncio.sleep``: the same simulated time."""
        await asyncio.sleep(example_s / SPEED)

    async def until(
        self, what: str, check: Callable[[], Awaitable[bool]], timeout_s: float = 10.0
    ) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if await check():
                return
            await asyncio.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}")

    async def healthy(self) -> None:
        """The examples' ``is_global_position_ok and is_home_position_ok`` loop."""

        async def ok() -> bool:
            health = await self.tel.health()
            return bool(health.is_global_position_ok and health.is_home_position_ok)

        await self.until("global position and home OK", ok)

    def truth(self) -> tuple[float, float, float]:
        """Where the mock has the vehicle now: north and east of home, height above it (m).

        Sampled at once, unlike telemetry that is up to a stream period (``SPEED`` times as
        much simulated time) old.
        """
        ep = self.server.endpoint(SYSID)
        v = self.server.world.vehicles[SYSID]
        (hx, hy), cell_m = ep.home_cells, ep.frame.cell_m
        return ((v.y - hy) * cell_m, (v.x - hx) * cell_m, ep.autopilot.altitude_m)

    async def first_home(self) -> HomePosition:
        """The examples' ``async for home in drone.telemetry.home(): break``."""
        async for home in self.tel.subscribe_home():
            return home
        raise AssertionError("no HOME_POSITION")

    async def sleep_measuring(self, example_s: float) -> tuple[float, float, float]:
        """``sleep(example_s)``, returning the mean NED velocity (m/s) over its last 3/4.

        A velocity, not a distance: how far a wall-clock sleep flies depends on the load, but
        distance over the mock's own elapsed time does not. The first quarter lets the new
        setpoint arrive.
        """
        await self.sleep(example_s / 4)
        (n0, e0, h0), t0 = self.truth(), self.server.clock.sim_s
        await self.sleep(example_s * 3 / 4)
        (n1, e1, h1), t1 = self.truth(), self.server.clock.sim_s
        dt = t1 - t0
        return ((n1 - n0) / dt, (e1 - e0) / dt, -(h1 - h0) / dt)

    async def mode_is(self, mode: FlightMode) -> bool:
        return bool(await self.tel.flight_mode() == mode)

    async def landed_and_disarmed(self) -> bool:
        return not await self.tel.in_air() and not await self.tel.armed()

    def distance_m(self, lat: float, lon: float, p_lat: float, p_lon: float) -> float:
        north = (p_lat - lat) * METRES_PER_DEG_LAT
        east = (p_lon - lon) * METRES_PER_DEG_LAT * math.cos(math.radians(lat))
        return math.hypot(north, east)

    async def distance_to_m(self, lat: float, lon: float) -> float:
        p = await self.tel.position()
        return self.distance_m(lat, lon, p.latitude_deg, p.longitude_deg)


@contextlib.asynccontextmanager
async def flying(tmp_path: Path, flavour: Flavour) -> AsyncIterator[Flight]:
    port = free_udp_port()
    config = dataclasses.replace(
        mavsdk_example_config(tmp_path / "run", flavour, port),
        autopilot_params=SETPOINT_LOSS_PARAMS[flavour],
    )
    async with running_server(config) as server:
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as drone:
            await drone.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await drone.first_autopilot(timeout_s=10)
            assert system is not None, "no autopilot"
            yield Flight(
                server=server,
                tel=TelemetryAsync(system),
                act=ActionAsync(system),
                off=OffboardAsync(system),
                mission=MissionAsync(system),
                mission_raw=MissionRawAsync(system),
                geofence=GeofenceAsync(system),
                param=ParamAsync(system),
                system=system,
                transponder=TransponderAsync(system),
                info=InfoAsync(system),
            )
        stats = server.endpoint(SYSID).stats
        assert stats.handler_errors == 0
        assert stats.bad_datagrams == 0


# -- the examples ----------------------------------------------------------------------------


async def takeoff_and_land(f: Flight) -> None:
    await f.healthy()
    await f.act.arm()
    await f.act.takeoff()
    await f.until("in air", f.tel.in_air)
    await f.sleep(10)
    takeoff_altitude = await f.act.get_takeoff_altitude()
    assert (await f.tel.position()).relative_altitude_m == pytest.approx(takeoff_altitude, abs=0.1)
    await f.act.land()
    await f.until("landed and disarmed", f.landed_and_disarmed)


async def telemetry_takeoff_and_land(f: Flight) -> None:
    await f.healthy()
    await f.act.arm()
    await f.act.set_takeoff_altitude(10.0)
    await f.act.takeoff()
    await f.sleep(10)
    assert (await f.tel.position()).relative_altitude_m == pytest.approx(10.0, abs=0.1)
    modes = {FlightMode.HOLD} if f.flavour is Flavour.PX4 else {FlightMode.OFFBOARD}
    assert await f.tel.flight_mode() in modes
    await f.act.land()
    await f.until("landing", lambda: f.mode_is(FlightMode.LAND))
    await f.until("landed and disarmed", f.landed_and_disarmed)


async def telemetry_flight_mode(f: Flight) -> None:
    boot = FlightMode.HOLD if f.flavour is Flavour.PX4 else FlightMode.STABILIZED
    assert await f.tel.flight_mode() == boot


async def telemetry_is_armed_is_in_air(f: Flight) -> None:
    assert await f.tel.armed() is False
    assert await f.tel.in_air() is False


async def all_params(f: Flight) -> None:
    params = await f.param.get_all_params()
    ints = {p.name: p.value for p in params.int_params}
    floats = {p.name: p.value for p in params.float_params}
    if f.flavour is Flavour.PX4:
        assert ints["SYS_FAILURE_EN"] == 0
        assert {"COM_OBL_RC_ACT", "NAV_DLL_ACT", "FLW_TGT_ALT_M"} <= set(ints)
        assert floats["MPC_XY_VEL_MAX"] == pytest.approx(12.0)
        assert {"MPC_ACC_HOR", "COM_OF_LOSS_T", "FLW_TGT_HT", "FLW_TGT_DST"} <= set(floats)
    else:
        assert ints["DISARM_DELAY"] == 10
        assert {"FOLL_ENABLE", "FOLL_SYSID"} <= set(ints)
        assert floats["WPNAV_SPEED"] == pytest.approx(1000.0)


async def firmware_version(f: Flight) -> None:
    version = await f.info.get_version()
    assert (version.flight_sw_major, version.flight_sw_minor) == (1, 14)


async def _offboard_start(f: Flight, setpoint: Callable[[], Awaitable[None]]) -> None:
    """Arm, one setpoint, start offboard: what every offboard example does first."""
    await f.healthy()
    await f.act.arm()
    await setpoint()
    await f.off.start()
    assert await f.off.is_active()


async def offboard_position_ned(f: Flight) -> None:
    await _offboard_start(f, lambda: f.off.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    await f.off.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
    await f.sleep(10)
    assert await f.mode_is(FlightMode.OFFBOARD)
    assert f.truth() == pytest.approx((0.0, 0.0, 5.0), abs=0.05)  # 5 m above home
    await f.off.set_position_ned(PositionNedYaw(5.0, 0.0, -5.0, 90.0))
    await f.sleep(10)
    assert f.truth() == pytest.approx((5.0, 0.0, 5.0), abs=0.05)
    assert (await f.tel.attitude_euler()).yaw_deg == pytest.approx(90.0, abs=0.5)
    await f.off.set_position_ned(PositionNedYaw(5.0, 10.0, -5.0, 90.0))
    await f.sleep(15)
    assert f.truth() == pytest.approx((5.0, 10.0, 5.0), abs=0.05)
    await f.off.set_position_ned(PositionNedYaw(0.0, 10.0, 0.0, 180.0))
    await f.sleep(10)
    assert f.truth() == pytest.approx((0.0, 10.0, 0.0), abs=0.05)
    await f.off.stop()
    await f.until("Hold", lambda: f.mode_is(FlightMode.HOLD))


async def _ardupilot_takeoff(f: Flight) -> None:
    """Take off and wait for the climb to end (ArduCopter ignores velocity targets before)."""
    await f.act.arm()
    await f.act.takeoff()

    async def climbed() -> bool:
        return bool(await f.tel.landed_state() == LandedState.IN_AIR)

    await f.until("take-off complete", climbed)


async def offboard_velocity_ned(f: Flight) -> None:
    zero = VelocityNedYaw(0.0, 0.0, 0.0, 0.0)
    if f.flavour is Flavour.ARDUPILOT:  # ArduCopter flies velocity only once in the air
        await _ardupilot_takeoff(f)
        await f.off.set_velocity_ned(zero)
        await f.off.start()
    else:
        await _offboard_start(f, lambda: f.off.set_velocity_ned(zero))
    await f.off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -2.0, 0.0))
    assert await f.sleep_measuring(4) == pytest.approx((0.0, 0.0, -2.0), abs=0.2)
    await f.off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 90.0))
    assert await f.sleep_measuring(4) == pytest.approx((2.0, 0.0, 0.0), abs=0.2)
    assert await f.mode_is(FlightMode.OFFBOARD)
    for north_m_s, east_m_s, yaw_deg in ((-2.0, 0.0, 270.0), (0.0, -2.0, 90.0), (0.0, 2.0, 90.0)):
        await f.off.set_velocity_ned(VelocityNedYaw(north_m_s, east_m_s, 0.0, yaw_deg))
        velocity = await f.sleep_measuring(4)
        assert velocity == pytest.approx((north_m_s, east_m_s, 0.0), abs=0.2)
    await f.off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 180.0))
    await f.sleep(2)
    await f.off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 1.0, 0.0))
    await f.sleep(4)
    await f.off.stop()


async def offboard_position_velocity_ned(f: Flight) -> None:
    await _offboard_start(f, lambda: f.off.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    await f.off.set_position_velocity_ned(
        PositionNedYaw(0.0, 0.0, -10.0, 0.0), VelocityNedYaw(0.0, 0.0, -1.0, 0.0)
    )
    await f.sleep(10)
    assert f.truth() == pytest.approx((0.0, 0.0, 10.0), abs=0.05)
    await f.off.set_position_velocity_ned(
        PositionNedYaw(50.0, 0.0, -10.0, 0.0), VelocityNedYaw(1.0, 0.0, 0.0, 0.0)
    )
    await f.sleep(20)
    p = (await f.tel.position_velocity_ned()).position
    # PX4 flies the feed-forward plus MPC_XY_P (0.95/s) times the error: the 1 m/s feed-forward
    # holds it 1/0.95 m past the point
    assert (p.north_m, p.east_m) == pytest.approx((50.0 + 1.0 / 0.95, 0.0), abs=0.1)
    await f.act.land()
    await f.off.stop()
    # As on PX4: stop() switches to Hold, which ends the landing just begun. Telemetry's
    # flight mode is the last HEARTBEAT's: wait for the next one (a loaded box read LAND still).
    await f.until("Hold after stop()", lambda: f.mode_is(FlightMode.HOLD), timeout_s=3.0)
    assert await f.tel.in_air()


async def offboard_velocity_body(f: Flight) -> None:
    zero = VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)
    if f.flavour is Flavour.ARDUPILOT:
        await _ardupilot_takeoff(f)
        await f.off.set_velocity_body(zero)
        await f.off.start()
    else:
        await _offboard_start(f, lambda: f.off.set_velocity_body(zero))
    await f.off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, -1.0, 60.0))
    await f.sleep(5)
    yaw_after_turn = (await f.tel.attitude_euler()).yaw_deg
    assert not math.isnan(yaw_after_turn)
    await f.off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, -60.0))
    await f.sleep(5)
    await f.off.set_velocity_body(zero)
    await f.sleep(2)
    centre = f.truth()
    await f.off.set_velocity_body(VelocityBodyYawspeed(5.0, 0.0, 0.0, 30.0))
    await f.sleep(6)
    # 5 m/s turning at 30 deg/s is a circle of 9.5 m radius; off the spot, never beyond 19 m
    away = f.truth()
    assert 2.0 < math.hypot(away[0] - centre[0], away[1] - centre[1]) < 19.5
    await f.sleep(9)
    await f.off.set_velocity_body(zero)
    await f.sleep(5)
    await f.off.set_velocity_body(VelocityBodyYawspeed(0.0, -5.0, 0.0, 30.0))
    await f.sleep(15)
    await f.off.set_velocity_body(zero)
    await f.sleep(8)
    assert await f.mode_is(FlightMode.OFFBOARD)
    await f.off.stop()


async def goto(f: Flight) -> None:
    await f.healthy()
    home = await f.first_home()
    absolute_altitude = home.absolute_altitude_m
    assert absolute_altitude == pytest.approx(488.0, abs=0.01)
    await f.act.arm()
    await f.act.takeoff()
    await f.sleep(1)
    await f.act.goto_location(GOTO[0], GOTO[1], absolute_altitude + 20.0, 0)

    async def there() -> bool:
        p = await f.tel.position()
        return await f.distance_to_m(*GOTO) < 0.5 and abs(p.relative_altitude_m - 20.0) < 0.1

    await f.until("the goto location", there)


async def mission(f: Flight) -> None:
    progress: list[tuple[int, int]] = []

    async def watch_progress() -> None:
        async for p in f.mission.subscribe_mission_progress():
            progress.append((p.current, p.total))

    items = [
        MissionItem(lat, lon, 25, 10, True, vehicle_action=MissionItem.VehicleAction.NONE)
        for lat, lon in MISSION_POINTS
    ]
    if f.flavour is Flavour.ARDUPILOT:  # item 0 is home; on the ground AUTO needs a take-off
        home = await f.first_home()
        items = [
            MissionItem(home.latitude_deg, home.longitude_deg, 0, 10, True),
            MissionItem(
                home.latitude_deg,
                home.longitude_deg,
                25,
                10,
                True,
                vehicle_action=MissionItem.VehicleAction.TAKEOFF,
            ),
            *items,
        ]
    async with asyncio.TaskGroup() as tg:
        watcher = tg.create_task(watch_progress())
        await f.mission.set_return_to_launch_after_mission(True)
        await f.mission.upload_mission(MissionPlan(items))
        await f.healthy()
        await f.act.arm()
        await f.mission.start_mission()
        await f.until("in air", f.tel.in_air)
        await f.until("landed after RTL", f.landed_and_disarmed, timeout_s=30)
        watcher.cancel()
    assert progress, "no mission progress reported"
    assert progress[-1][0] == progress[-1][1]  # all items done
    assert await f.mission.is_mission_finished()
    assert await f.distance_to_m(*_home(f)) < 0.5
    downloaded = await f.mission.download_mission()
    flown = [(i.latitude_deg, i.longitude_deg) for i in downloaded.mission_items][-3:]
    assert [c for p in flown for c in p] == pytest.approx(
        [c for p in MISSION_POINTS for c in p], abs=1e-7
    )


def _home(f: Flight) -> tuple[float, float]:
    ep = f.server.endpoint(SYSID)
    home = ep.frame.ned_to_global(ep.frame.point_to_ned(*ep.home_cells, 0.0))
    return home.lat_deg, home.lon_deg


async def geofence(f: Flight) -> None:
    home = await f.first_home()
    latitude, longitude = home.latitude_deg, home.longitude_deg
    await f.sleep(1)
    p1 = Point(latitude - 0.0001, longitude - 0.0001)
    p2 = Point(latitude + 0.0001, longitude - 0.0001)
    p3 = Point(latitude + 0.0001, longitude + 0.0001)
    p4 = Point(latitude - 0.0001, longitude + 0.0001)
    polygon = Polygon([p1, p2, p3, p4], FenceType.INCLUSION)
    circle = Circle(Point(0, 0), 0, FenceType.INCLUSION)
    ep = f.server.endpoint(SYSID)
    refused: GeofenceResult | None = None
    try:
        await f.geofence.upload_geofence(GeofenceData([polygon], [circle]))
    except GeofenceError as error:
        refused = error.result
    if refused is not None:
        # mavsdk 4.1's binding hands the C library an empty GeofenceData (NO_MISSION_AVAILABLE,
        # reported as INVALID_ARGUMENT) and nothing reaches the wire; upload the items
        # upload_geofence would have sent through MissionRaw instead.
        assert refused is GeofenceResult.INVALID_ARGUMENT
        assert ep.stats.received_by_type["MISSION_COUNT"] == 0
        await f.mission_raw.upload_geofence(_fence_items([p1, p2, p3, p4], circle))
    stored = ep.missions.plans[MAV_MISSION_TYPE_FENCE]
    assert [i.command for i in stored] == [5001] * 4 + [5003]  # vertices, circle
    downloaded = await f.geofence.download_geofence()
    assert len(downloaded.polygons) == 1
    assert len(downloaded.polygons[0].points) == 4
    await f.geofence.clear_geofence()
    assert not ep.missions.plans[MAV_MISSION_TYPE_FENCE]
    # Rally points: the third plan type, stored and returned.
    rally = _raw_item(0, 5100, 0.0, home.latitude_deg, home.longitude_deg, 20.0, 2)
    await f.mission_raw.upload_rally_points([rally])
    assert len(await f.mission_raw.download_rallypoints()) == 1


def _raw_item(
    seq: int, command: int, param1: float, lat: float, lon: float, z: float, mission_type: int
) -> RawMissionItem:
    return RawMissionItem(
        seq,
        MAV_FRAME_GLOBAL_INT,
        command,
        1 if seq == 0 else 0,
        0,
        param1,
        0.0,
        0.0,
        0.0,
        round(lat * 1e7),
        round(lon * 1e7),
        z,
        mission_type,
    )


def _fence_items(points: list[Point], circle: Circle) -> list[RawMissionItem]:
    fence = MAV_MISSION_TYPE_FENCE
    items = [
        _raw_item(i, 5001, len(points), p.latitude_deg, p.longitude_deg, 0.0, fence)
        for i, p in enumerate(points)
    ]
    c = circle.point
    items.append(
        _raw_item(len(points), 5003, circle.radius, c.latitude_deg, c.longitude_deg, 0.0, fence)
    )
    return items


async def do_orbit(f: Flight) -> None:
    await f.healthy()
    position = await f.tel.position()
    orbit_height = position.absolute_altitude_m + 10
    await f.act.arm()
    await f.act.takeoff()
    await f.sleep(10)
    await f.act.do_orbit(
        radius_m=10,
        velocity_ms=2,
        yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
        latitude_deg=ORBIT_CENTRE[0],
        longitude_deg=ORBIT_CENTRE[1],
        absolute_altitude_m=orbit_height,
    )
    await f.sleep(30)  # 45 m to the circle at 10 m/s, then round it at 2 m/s
    samples = []
    for _ in range(10):
        samples.append(await f.distance_to_m(*ORBIT_CENTRE))
        await f.sleep(3)
    assert samples == pytest.approx([10.0] * len(samples), abs=0.5)
    assert (await f.tel.position()).relative_altitude_m == pytest.approx(10.0, abs=0.1)
    await f.act.return_to_launch()
    await f.until("RTL", lambda: f.mode_is(FlightMode.RETURN_TO_LAUNCH))


async def failure_injection(f: Flight) -> None:
    failure = f.failure  # as System() has it: the plugin reads SYS_FAILURE_EN (0) at once
    await f.healthy()
    await f.param.set_param_int("SYS_FAILURE_EN", 1)
    await f.act.arm()
    await f.act.takeoff()
    await f.sleep(5)
    position = await f.tel.position()
    await f.act.goto_location(
        position.latitude_deg, position.longitude_deg, position.absolute_altitude_m + 20.0, 0
    )
    await f.sleep(5)
    await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, instance=0)

    async def no_fix() -> bool:
        return bool((await f.tel.gps_info()).fix_type == FixType.NO_FIX)

    await f.until("GPS fix lost", no_fix)
    await f.sleep(20)
    await f.param.set_param_int("SYS_FAILURE_EN", 0)
    assert f.server.endpoint(SYSID).autopilot.params["SYS_FAILURE_EN"] == 0


async def follow_me_example(f: Flight) -> None:
    await f.healthy()
    await f.act.arm()
    conf = Config(8.0, 2.0, 0.02, Config.FollowAltitudeMode.TARGET_GPS, 10, 0)
    await f.follow_me.set_config(conf)
    await f.act.takeoff()
    await f.sleep(8)
    await f.follow_me.start()
    await f.until("Follow Me", lambda: f.mode_is(FlightMode.FOLLOW_ME))
    await f.sleep(8)
    target = TargetLocation(0, 0, 0, 0, 0, 0)
    start = await f.distance_to_m(*MISSION_POINTS[-1])
    for latitude, longitude in MISSION_POINTS:
        target.latitude_deg = latitude
        target.longitude_deg = longitude
        target.absolute_altitude_m = 480.0
        target.velocity_x_m_s = 0
        target.velocity_y_m_s = 0
        target.velocity_z_m_s = 0
        await f.follow_me.set_target_location(target)
        await f.sleep(2)
    # The vehicle heads for the target (2 m in front of it, at 1 m: 480 + 8 m is the ground).
    await f.until("near the last target", lambda: _closer(f, MISSION_POINTS[-1], 3.0))
    assert start > 20.0
    await f.follow_me.stop()
    await f.sleep(5)
    await f.act.land()
    await f.until("landed and disarmed", f.landed_and_disarmed)


async def _closer(f: Flight, point: tuple[float, float], within_m: float) -> bool:
    return await f.distance_to_m(*point) < within_m


async def transponder(f: Flight) -> None:
    async def first() -> int:
        async for vehicle in f.transponder.subscribe_transponder():
            return int(vehicle.icao_address)
        return -1

    assert await asyncio.wait_for(first(), timeout=5) == TARGET_ICAO


EXAMPLES: dict[str, Callable[[Flight], Awaitable[None]]] = {
    f.__name__: f
    for f in (
        takeoff_and_land,
        telemetry_takeoff_and_land,
        telemetry_flight_mode,
        telemetry_is_armed_is_in_air,
        all_params,
        firmware_version,
        offboard_position_ned,
        offboard_velocity_ned,
        offboard_position_velocity_ned,
        offboard_velocity_body,
        goto,
        mission,
        geofence,
        do_orbit,
        failure_injection,
        follow_me_example,
        transponder,
    )
}
#: The examples that apply to ArduCopter (or have an ArduPilot equivalent, see the docstring).
ARDUPILOT_EXAMPLES = MAVSDK_ARDUPILOT_EXAMPLES
CASES = [pytest.param(Flavour.PX4, name, id=f"px4-{name}") for name in EXAMPLES] + [
    pytest.param(Flavour.ARDUPILOT, name, id=f"ardupilot-{name}") for name in ARDUPILOT_EXAMPLES
]


@pytest.mark.asyncio
@pytest.mark.parametrize(("flavour", "example"), CASES)
async def test_mavsdk_example(tmp_path: Path, flavour: Flavour, example: str) -> None:
    async with flying(tmp_path, flavour) as flight:
        await EXAMPLES[example](flight)


def test_the_native_and_the_legacy_api_fly_the_same_examples() -> None:
    assert tuple(EXAMPLES) == MAVSDK_EXAMPLES
