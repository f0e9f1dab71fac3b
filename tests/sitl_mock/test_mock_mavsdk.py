"""A real MAVSDK 4 client flies a mock vehicle: connect, telemetry, arm, takeoff, offboard, land."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.offboard import OffboardError, PositionNedYaw
from mavsdk.plugins.telemetry import FlightMode
from sitl_mock_testkit import free_udp_port, running_server, write_small_mission

from companion.mavlink_facts import Flavour
from sitl_mock.serve import ServeConfig

pytestmark = pytest.mark.integration

SPEED = 4.0
SYSID = 2


async def wait_for(what: str, check: Callable[[], Awaitable[bool]], timeout_s: float = 8.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if await check():
            return
        await asyncio.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.asyncio
@pytest.mark.parametrize("flavour", [Flavour.PX4, Flavour.ARDUPILOT], ids=["px4", "ardupilot"])
async def test_mavsdk_flies_the_mock(tmp_path: Path, flavour: Flavour) -> None:
    # The target shuttles along y = 10 so the chase outlasts the test (tracker: 3.75 m/s).
    shuttle = [[29, 10], [11, 10], [29, 10], [11, 10]]
    mission = write_small_mission(tmp_path, waypoints=shuttle)
    port = free_udp_port()
    config = ServeConfig(
        mission_path=mission,
        speed=SPEED,
        flavour=flavour,
        base_port=port - SYSID + 1,
        out_dir=tmp_path / "run",
        grace_s=0.2,
    )
    async with running_server(config) as server:
        ep = server.endpoint(SYSID)
        cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        async with Mavsdk(cfg) as drone:
            await drone.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await drone.first_autopilot(timeout_s=10)
            assert system is not None
            tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)

            async def position_valid() -> bool:
                return not math.isnan((await tel.position()).latitude_deg)

            await wait_for("a position", position_valid)
            home = server.world.vehicles[SYSID]
            # NED (0, 0, 0) is the vehicle's home, as on PX4 SITL: here, where it stands
            origin = ep.telemetry.local_origin
            pos = await tel.position_velocity_ned()
            assert pos.position.north_m == pytest.approx(home.y * 5.0 - origin.north_m, abs=0.01)
            assert pos.position.east_m == pytest.approx(home.x * 5.0 - origin.east_m, abs=0.01)
            assert not await tel.armed()
            assert not await tel.in_air()

            await act.arm()
            await act.takeoff()

            async def in_air() -> bool:
                return bool(await tel.in_air())

            await wait_for("in air", in_air)
            assert await tel.armed()

            async def climbed() -> bool:
                return ep.autopilot.landed_state == 2  # IN_AIR: the take-off climb is over

            await wait_for("take-off complete", climbed)
            # cell (6.5, 4.5) of the map, in the vehicle's local frame
            goal_n, goal_e, goal_d = 4.5 * 5.0 - origin.north_m, 6.5 * 5.0 - origin.east_m, -8.0
            setpoint = PositionNedYaw(goal_n, goal_e, goal_d, 0.0)
            if flavour is Flavour.PX4:
                with pytest.raises(OffboardError):
                    await off.start()  # no setpoint yet: offboard is not available
            # One setpoint makes it available (MAVSDK keeps streaming it), as in PX4.
            await off.set_position_ned(setpoint)
            await off.start()

            async def offboard_mode() -> bool:
                return await tel.flight_mode() == FlightMode.OFFBOARD

            await wait_for("OFFBOARD", offboard_mode)

            async def converged() -> bool:
                p = (await tel.position_velocity_ned()).position
                return (
                    math.hypot(p.north_m - goal_n, p.east_m - goal_e) < 0.05
                    and abs(p.down_m - goal_d) < 0.05
                )

            try:
                await wait_for("the vehicle at the setpoint", converged, timeout_s=10)
            except AssertionError:
                w = server.world.vehicles[SYSID]
                p = (await tel.position_velocity_ned()).position
                raise AssertionError(
                    f"not converged: world {w}, mode {ep.autopilot.mode}, alt "
                    f"{ep.autopilot.altitude_m}, ls {ep.autopilot.landed_state} mavsdk {p} "
                    f"stats {ep.stats.as_dict()}"
                ) from None
            v = server.world.vehicles[SYSID]
            assert (v.x, v.y) == pytest.approx((6.5, 4.5), abs=0.01)

            await off.stop()

            async def holding() -> bool:
                return await tel.flight_mode() == FlightMode.HOLD

            if flavour is Flavour.PX4:
                await wait_for("Hold", holding)
            else:
                assert ep.autopilot.mode.name == "BRAKE"
            await act.land()

            async def landed() -> bool:
                return not await tel.in_air() and not await tel.armed()

            await wait_for("landed and disarmed", landed, timeout_s=10)
        assert ep.stats.bad_datagrams == 0
        assert ep.stats.handler_errors == 0
        assert ep.stats.rejected_setpoints == 0
        assert server.world.vehicles[SYSID].collisions == 0
