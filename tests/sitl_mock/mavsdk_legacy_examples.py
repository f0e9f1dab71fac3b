"""MAVSDK-Python's examples on the legacy gRPC API (mavsdk<4): one example against one vehicle.

    python mavsdk_legacy_examples.py [--flavour px4|ardupilot] [--speed K] EXAMPLE PORT

Run by the interpreter of a ``mavsdk>=3.17,<4`` virtualenv (the two majors cannot share one),
so it imports nothing from uavtrack or pytest: tests/sitl_mock/test_mock_mavsdk_legacy.py
starts the mock and runs it. Each example makes the MAVSDK calls of its namesake in
mavlink/MAVSDK-Python's ``examples/`` folder in the same order, ``System()`` and
``connect(system_address="udpin://0.0.0.0:PORT")`` first, with the example's sleeps divided by
``--speed`` (the mock's), then checks what the example only prints. The checks and the
ArduPilot variants are test_mock_mavsdk_examples.py's (its native 4.x twin), read from
telemetry: this process cannot see the mock's truth.

Exit status 0: the example did what it does on PX4 SITL (or ArduPilot SITL); 1: it did not,
with a one-line reason on stderr; 2: bad arguments. Logging (mavsdk_server's too) goes to stdout.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import warnings
from collections.abc import Awaitable, Callable

from mavsdk_legacy_drone import (
    ARDUPILOT,
    PX4,
    Mismatch,
    Run,
    check,
    connect,
    distance_m,
    first,
    near,
    observe_is_in_air,
    poll,
    printing,
    until,
    within,
)
from mavsdk_legacy_offboard import (
    offboard_position_ned,
    offboard_position_velocity_ned,
    offboard_velocity_body,
    offboard_velocity_ned,
)
from mavsdk_legacy_plans import MISSION_POINTS, geofence, mission

with warnings.catch_warnings():  # the rename notice, see mavsdk_legacy_drone
    warnings.simplefilter("ignore", FutureWarning)
    from mavsdk.action import OrbitYawBehavior
    from mavsdk.failure import FailureType, FailureUnit
    from mavsdk.follow_me import Config, TargetLocation
    from mavsdk.telemetry import FixType, FlightMode, Position

#: Where the examples fly (the coordinates are the examples' own).
GOTO = (47.397606, 8.543060)
ORBIT_CENTRE = (47.398036222362471, 8.5450146439425509)
#: PX4 SITL's default home is 488 m AMSL; the mock puts the `single` mission's there.
HOME_AMSL_M = 488.0


async def takeoff_and_land(r: Run) -> None:
    d = r.drone
    async with printing(d.telemetry.status_text()):
        await r.connected()
        await r.healthy()
        await d.action.arm()
        await d.action.takeoff()
        await until("in air", d.telemetry.in_air(), bool)
        await r.sleep(10)
        takeoff_altitude_m = await d.action.get_takeoff_altitude()
        altitude_m = (await first(d.telemetry.position())).relative_altitude_m
        near(altitude_m, takeoff_altitude_m, 0.1, "altitude 10 s after take-off")
        await d.action.land()
    await r.landed_and_disarmed()


async def telemetry_takeoff_and_land(r: Run) -> None:
    d = r.drone
    await r.connected()
    async with (
        printing(d.telemetry.position()) as altitudes,
        printing(d.telemetry.flight_mode()) as modes,
        asyncio.TaskGroup() as tg,
    ):
        termination = tg.create_task(observe_is_in_air(d))
        await r.healthy()
        await d.action.arm()
        await d.action.set_takeoff_altitude(10.0)
        await d.action.takeoff()
        await r.sleep(10)
        # The example's 10 s is a wall sleep scaled by the speed; a mock that a loaded box
        # slowed meanwhile may still be in its last metre: give it up to 10 s more to get there.
        altitude = (await first(d.telemetry.position())).relative_altitude_m
        for _ in range(20):
            if abs(altitude - 10.0) <= 0.1:
                break
            await r.sleep(0.5)
            altitude = (await first(d.telemetry.position())).relative_altitude_m
        near(altitude, 10.0, 0.1, "altitude")
        hover = FlightMode.HOLD if r.px4 else FlightMode.OFFBOARD  # ArduCopter GUIDED
        check(await first(d.telemetry.flight_mode()) == hover, f"not in {hover} after take-off")
        await d.action.land()
        await within("landed", termination)
    check(FlightMode.LAND in modes, f"never in LAND (flight modes seen: {set(modes)})")
    printed = {round(p.relative_altitude_m) for p in altitudes}
    check(10 in printed, f"never printed altitude 10, only {sorted(printed)}")
    await r.landed_and_disarmed()


async def telemetry_flight_mode(r: Run) -> None:
    await r.connected()
    boot = FlightMode.HOLD if r.px4 else FlightMode.STABILIZED
    mode = await first(r.drone.telemetry.flight_mode())
    check(mode == boot, f"boot flight mode {mode}, expected {boot}")


async def telemetry_is_armed_is_in_air(r: Run) -> None:
    telemetry = r.drone.telemetry
    async with printing(telemetry.armed()) as armed, printing(telemetry.in_air()) as in_air:

        async def printed() -> bool:
            return bool(armed and in_air)

        await poll("is_armed and is_in_air printed", printed)
    check(armed[0] is False and in_air[0] is False, f"armed {armed[0]}, in air {in_air[0]}")


async def all_params(r: Run) -> None:
    params = await r.drone.param.get_all_params()
    ints = {p.name: p.value for p in params.int_params}
    floats = {p.name: p.value for p in params.float_params}
    if r.px4:
        check(ints.get("SYS_FAILURE_EN") == 0, "SYS_FAILURE_EN is not an INT32 0")
        for name in ("COM_OBL_RC_ACT", "NAV_DLL_ACT", "FLW_TGT_ALT_M"):
            check(name in ints, f"no INT32 {name}")
        near(floats.get("MPC_XY_VEL_MAX", float("nan")), 12.0, 1e-6, "MPC_XY_VEL_MAX")
        for name in ("MPC_ACC_HOR", "COM_OF_LOSS_T", "FLW_TGT_HT", "FLW_TGT_DST"):
            check(name in floats, f"no REAL32 {name}")
    else:
        check(ints.get("DISARM_DELAY") == 10, "DISARM_DELAY is not an integer 10")
        for name in ("FOLL_ENABLE", "FOLL_SYSID"):
            check(name in ints, f"no integer {name}")
        near(floats.get("WPNAV_SPEED", float("nan")), 1000.0, 1e-3, "WPNAV_SPEED")


async def firmware_version(r: Run) -> None:
    await r.connected()
    version = await r.drone.info.get_version()
    got = (version.flight_sw_major, version.flight_sw_minor)
    check(got == (1, 14), f"flight software {got}, expected (1, 14)")


async def goto(r: Run) -> None:
    d = r.drone
    await r.connected()
    await r.healthy()
    absolute_altitude_m = (await first(d.telemetry.home())).absolute_altitude_m
    near(absolute_altitude_m, HOME_AMSL_M, 0.01, "home AMSL altitude")
    await d.action.arm()
    await d.action.takeoff()
    await r.sleep(1)
    await d.action.goto_location(GOTO[0], GOTO[1], absolute_altitude_m + 20.0, 0)

    def there(p: Position) -> bool:
        return distance_m(p, *GOTO) < 0.5 and abs(p.relative_altitude_m - 20.0) < 0.1

    # The climb and the leg take about 45 simulated seconds, 9 wall ones at 5x; a loaded box
    # slows the mock (CI: 4.4x of 5x) and, more, this client and its mavsdk_server. 40 s stays
    # inside the example's 60.
    await r.reach("the goto location", there, timeout_s=40.0)


async def do_orbit(r: Run) -> None:
    d = r.drone
    await r.connected()
    await r.healthy()
    position = await first(d.telemetry.position())
    orbit_height_m = position.absolute_altitude_m + 10
    await d.action.arm()
    await d.action.takeoff()
    await r.sleep(10)
    await d.action.do_orbit(
        radius_m=10,
        velocity_ms=2,
        yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
        latitude_deg=ORBIT_CENTRE[0],
        longitude_deg=ORBIT_CENTRE[1],
        absolute_altitude_m=orbit_height_m,
    )
    await r.sleep(30)  # 45 m to the circle at 10 m/s, then round it at 2 m/s
    for _ in range(10):  # the distance to the centre holds along the circle, however old
        near(await r.distance_to_m(*ORBIT_CENTRE), 10.0, 0.5, "distance to the orbit's centre")
        await r.sleep(3)
    near((await first(d.telemetry.position())).relative_altitude_m, 10.0, 0.1, "orbit height")
    await d.action.return_to_launch()
    await r.mode_becomes(FlightMode.RETURN_TO_LAUNCH)


async def failure_injection(r: Run) -> None:
    d = r.drone
    await r.connected()
    await r.healthy()
    await d.param.set_param_int("SYS_FAILURE_EN", 1)
    await d.action.arm()
    await d.action.takeoff()
    await r.sleep(5)
    position = await until(
        "a position", d.telemetry.position(), lambda p: bool(p.latitude_deg and p.longitude_deg)
    )
    await d.action.goto_location(
        position.latitude_deg, position.longitude_deg, position.absolute_altitude_m + 20.0, 0
    )
    await r.sleep(5)
    await d.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, instance=0)
    await until("GPS fix lost", d.telemetry.gps_info(), lambda g: g.fix_type == FixType.NO_FIX)
    await r.sleep(20)
    await d.param.set_param_int("SYS_FAILURE_EN", 0)
    check(await d.param.get_param_int("SYS_FAILURE_EN") == 0, "SYS_FAILURE_EN is not back to 0")


async def follow_me_example(r: Run) -> None:
    d = r.drone
    await r.connected()
    await r.healthy()
    await d.action.arm()
    conf = Config(8.0, 2.0, 0.02, Config.FollowAltitudeMode.TARGET_GPS, 10, 0)
    await d.follow_me.set_config(conf)
    await d.action.takeoff()
    await r.sleep(8)
    await d.follow_me.start()
    await r.mode_becomes(FlightMode.FOLLOW_ME)
    await r.sleep(8)
    target = TargetLocation(0, 0, 0, 0, 0, 0)
    start_m = await r.distance_to_m(*MISSION_POINTS[-1])
    for latitude, longitude in MISSION_POINTS:
        target.latitude_deg = latitude
        target.longitude_deg = longitude
        target.absolute_altitude_m = 480.0
        target.velocity_x_m_s = 0
        target.velocity_y_m_s = 0
        target.velocity_z_m_s = 0
        await d.follow_me.set_target_location(target)
        await r.sleep(2)

    # The vehicle heads for the target (2 m in front of it, at 1 m: 480 + 8 m is the ground).
    await r.reach("near the last target", lambda p: distance_m(p, *MISSION_POINTS[-1]) < 3.0)
    check(start_m > 20.0, f"started only {start_m:.1f} m from the last target")
    await d.follow_me.stop()
    await r.sleep(5)
    await d.action.land()
    await r.landed_and_disarmed()


async def transponder(r: Run) -> None:
    vehicle = await until("a transponder", r.drone.transponder.transponder(), bool, 5.0)
    icao = int(vehicle.icao_address)
    check(icao == r.target_icao, f"transponder ICAO {icao:#x}, expected {r.target_icao:#x}")


EXAMPLES: dict[str, Callable[[Run], Awaitable[None]]] = {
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


async def fly(args: argparse.Namespace) -> None:
    async with (
        asyncio.timeout(args.timeout_s),
        connect(args.port, args.flavour, args.speed, args.target_icao, args.grpc_port) as run,
    ):
        await EXAMPLES[args.example](run)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("example", choices=sorted(EXAMPLES))
    parser.add_argument("port", type=int, help="UDP port the vehicle sends to (PX4 SITL: 14540)")
    parser.add_argument("--flavour", choices=(PX4, ARDUPILOT), default=PX4)
    parser.add_argument("--speed", type=float, default=1.0, help="the mock's --speed")
    parser.add_argument("--target-icao", type=lambda s: int(s, 0), default=0xA1B2C3)
    parser.add_argument("--timeout-s", type=float, default=120.0, help="wall seconds in all")
    parser.add_argument(
        "--grpc-port", type=int, default=None, help="the mavsdk_server's gRPC port (default: any)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(
        stream=sys.stdout,
        level=logging.INFO,
        format="%(relativeCreated)7.0f ms %(name)s: %(message)s",
    )
    try:
        asyncio.run(fly(args))
    except Exception as error:
        print(f"{args.example}: {_reason(error, args.timeout_s)}", file=sys.stderr)
        return 1
    return 0


def _reason(error: BaseException, timeout_s: float) -> str:
    """One line: the first error, out of the TaskGroups an example's printing tasks run in."""
    while isinstance(error, BaseExceptionGroup):
        error = error.exceptions[0]
    if isinstance(error, Mismatch):
        text = str(error)
    elif isinstance(error, TimeoutError):
        text = f"not done within {timeout_s} s"
    else:  # a MAVSDK error (ActionError, OffboardError, ...) is a failure too
        text = f"{type(error).__name__}: {error}"
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())
