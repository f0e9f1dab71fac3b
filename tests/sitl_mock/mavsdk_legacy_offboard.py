"""The four offboard examples on the legacy API (see mavsdk_legacy_examples.py).

Positions are checked where the vehicle holds still, or half-way through a phase against the
simulated time flown (the mock's LOCAL_POSITION_NED is fresh when sent, but comes at most every
0.1 wall seconds, which is ``speed`` times as much simulated time).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Awaitable

from mavsdk_legacy_drone import Run, check, first, near, printing, until

with warnings.catch_warnings():  # the rename notice, see mavsdk_legacy_drone
    warnings.simplefilter("ignore", FutureWarning)
    from mavsdk.offboard import PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw
    from mavsdk.telemetry import FlightMode, LandedState


#: How far off a quantity that grows with a phase's length may be: at 10x a 4 s phase is a 0.4 s
#: wall sleep, which 50 ms late makes an eighth longer and a mock clock at 9x a tenth shorter.
TIMED_TOLERANCE = 0.25


async def _offboard_start(r: Run, setpoint: Awaitable[None]) -> None:
    """Connect, arm, one setpoint, start offboard: what every offboard example does first."""
    await r.connected()
    await r.healthy()
    await r.drone.action.arm()
    await setpoint
    await r.drone.offboard.start()
    check(await r.drone.offboard.is_active(), "offboard not active after start()")


async def _ardupilot_start(r: Run, setpoint: Awaitable[None]) -> None:
    """ArduCopter flies velocity targets only once the take-off's climb is over."""
    await r.connected()
    await r.drone.action.arm()
    await r.drone.action.takeoff()
    await until("take-off complete", r.drone.telemetry.landed_state(), LandedState.IN_AIR.__eq__)
    await setpoint
    await r.drone.offboard.start()


def _stayed_offboard(modes: list[object]) -> None:
    """Offboard from its first HEARTBEAT on (read in the background: one comes a wall second)."""
    check(bool(modes) and modes[0] == FlightMode.OFFBOARD, f"not in offboard: {modes[:1]}")
    check(set(modes) == {FlightMode.OFFBOARD}, f"left offboard: flight modes {modes}")


async def _yaw_deg(r: Run) -> float:
    return float((await first(r.drone.telemetry.attitude_euler())).yaw_deg)


def _turned_deg(yaw_deg: float, from_deg: float) -> float:
    return (yaw_deg - from_deg + 180.0) % 360.0 - 180.0


async def offboard_position_ned(r: Run) -> None:
    off = r.drone.offboard
    await _offboard_start(r, off.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    async with printing(r.drone.telemetry.flight_mode()) as modes:
        await _hold_position_ned(r, (0.0, 0.0, -5.0, 0.0), 10)
        await _hold_position_ned(r, (5.0, 0.0, -5.0, 90.0), 10)
        await _hold_position_ned(r, (5.0, 10.0, -5.0, 90.0), 15)
    _stayed_offboard(modes)
    await _hold_position_ned(r, (0.0, 10.0, 0.0, 180.0), 10)  # on the ground: may disarm
    await off.stop()
    await r.mode_becomes(FlightMode.HOLD)


async def _hold_position_ned(
    r: Run, setpoint: tuple[float, float, float, float], example_s: float
) -> None:
    north_m, east_m, down_m, yaw_deg = setpoint
    await r.drone.offboard.set_position_ned(PositionNedYaw(*setpoint))
    await r.sleep(example_s)
    at = await r.ned()
    for got, want, axis in zip(at, (north_m, east_m, -down_m), "NEU", strict=True):
        near(got, want, 0.1, f"{axis} (m) at setpoint {setpoint[:3]}")
    if down_m < 0:  # in the air: on the ground the mock, like PX4, holds the heading
        near(_turned_deg(await _yaw_deg(r), yaw_deg), 0.0, 0.5, "yaw off the setpoint's")


async def offboard_velocity_ned(r: Run) -> None:
    off = r.drone.offboard
    zero = VelocityNedYaw(0.0, 0.0, 0.0, 0.0)
    if r.px4:
        await _offboard_start(r, off.set_velocity_ned(zero))
    else:
        await _ardupilot_start(r, off.set_velocity_ned(zero))
    async with printing(r.drone.telemetry.flight_mode()) as modes:
        await _fly_velocity_ned(r)
    _stayed_offboard(modes)
    await off.stop()


async def _fly_velocity_ned(r: Run) -> None:
    off = r.drone.offboard
    start = await r.ned()
    await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -2.0, 0.0))
    climb, _ = await r.midway(4, lambda: first(r.drone.telemetry.velocity_ned()))
    near(climb.down_m_s, -2.0, 0.2, "climb rate (m/s down)")
    await off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 90.0))
    north, flown_s = await r.midway(4, r.ned)
    # How far depends on how fast the mock's clock ran meanwhile; 2 s at 2 m/s is 4 m.
    north_m = north[0] - start[0]
    check(north_m > 2.0, f"{north_m:.2f} m north after {flown_s:.1f} s of 2 m/s north")
    # The climb rate is checked above; how high 4 wall seconds of it took the vehicle depends on
    # the mock's clock too (CI: 5.76 m at 4.1x of 5x, 3.24 m at 3.5x), so the height only bounds
    # it, as north and every leg below are: at least a quarter of the 8 m.
    climbed_m = north[2] - start[2]
    check(
        2.0 < climbed_m <= 8.0 * (1 + TIMED_TOLERANCE), f"{climbed_m:.2f} m climbed in 4 s of 2 m/s"
    )
    for north_m_s, east_m_s, yaw_deg in ((-2.0, 0.0, 270.0), (0.0, -2.0, 90.0), (0.0, 2.0, 90.0)):
        before = await r.ned()
        await off.set_velocity_ned(VelocityNedYaw(north_m_s, east_m_s, 0.0, yaw_deg))
        await r.sleep(4)
        after = await r.ned()
        # Each leg goes the way it was told. How far depends on how fast the mock's clock ran
        # while the script slept and on the vehicle's acceleration limit (a reversal first
        # brakes the last leg's 2 m/s), so each leg is judged by how far it went its own way
        # (at least a quarter of 8 m), not by the four cancelling out.
        moved = (after[0] - before[0], after[1] - before[1])
        along = (moved[0] * north_m_s + moved[1] * east_m_s) / 2.0
        check(along > 2.0, f"{along:.2f} m along ({north_m_s}, {east_m_s}) m/s in a 4 s leg")
    await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 180.0))
    await r.sleep(2)
    still = await r.ned()
    await r.sleep(1)
    drift_m = math.dist((await r.ned())[:2], still[:2])
    check(drift_m < 0.5, f"drifted {drift_m:.2f} m at zero velocity")
    await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 1.0, 0.0))
    await r.sleep(4)


async def offboard_position_velocity_ned(r: Run) -> None:
    off = r.drone.offboard
    await _offboard_start(r, off.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    async with printing(r.drone.telemetry.position_velocity_ned()) as odometry:
        await off.set_position_velocity_ned(
            PositionNedYaw(0.0, 0.0, -10.0, 0.0), VelocityNedYaw(0.0, 0.0, -1.0, 0.0)
        )
        await r.sleep(10)
        near((await r.ned())[2], 10.0, 0.1, "height (m) at the first setpoint")
        await off.set_position_velocity_ned(
            PositionNedYaw(50.0, 0.0, -10.0, 0.0), VelocityNedYaw(1.0, 0.0, 0.0, 0.0)
        )
        await r.sleep(20)
        north_m, east_m, _ = await r.ned()
        # PX4 flies the feed-forward plus MPC_XY_P (0.95/s) times the error: the 1 m/s
        # feed-forward holds it 1/0.95 m past the point
        near(north_m, 50.0 + 1.0 / 0.95, 0.1, "north (m) at the second setpoint")
        near(east_m, 0.0, 0.1, "east (m) at the second setpoint")
        await r.drone.action.land()
        await off.stop()
    check(bool(odometry), "print_z_velocity printed nothing")
    # As on PX4: stop() switches to Hold, which ends the landing just begun.
    await r.mode_becomes(FlightMode.HOLD)
    check(await first(r.drone.telemetry.in_air()), "landed although Hold ended the landing")


async def offboard_velocity_body(r: Run) -> None:
    off = r.drone.offboard
    zero = VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)
    if r.px4:
        await _offboard_start(r, off.set_velocity_body(zero))
    else:
        await _ardupilot_start(r, off.set_velocity_body(zero))
    async with printing(r.drone.telemetry.flight_mode()) as modes:
        await _fly_velocity_body(r)
    _stayed_offboard(modes)
    await off.stop()


async def _fly_velocity_body(r: Run) -> None:
    off = r.drone.offboard
    zero = VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)
    start, start_yaw_deg = await r.ned(), await _yaw_deg(r)
    await off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, -1.0, 60.0))
    yaw_deg, turned_s = await r.midway(5, lambda: _yaw_deg(r))
    turned_deg = _turned_deg(yaw_deg, start_yaw_deg)  # 150 to 210° at 60 deg/s: ±180° wrapped
    check(abs(turned_deg) > 60.0, f"turned {turned_deg:.0f}° in {turned_s:.1f} s at 60 deg/s")
    await off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, -60.0))
    await r.sleep(5)
    await off.set_velocity_body(zero)
    await r.sleep(2)
    centre = await r.ned()
    near(centre[2] - start[2], 5.0, TIMED_TOLERANCE * 5.0, "height climbed at 1 m/s for 5 s (m)")
    await off.set_velocity_body(VelocityBodyYawspeed(5.0, 0.0, 0.0, 30.0))
    halfway, _ = await r.midway(15, r.ned)
    _half_circle(math.dist(halfway[:2], centre[:2]), "forward")
    await off.set_velocity_body(zero)
    await r.sleep(5)
    away = await r.ned()
    await off.set_velocity_body(VelocityBodyYawspeed(0.0, -5.0, 0.0, 30.0))
    halfway, _ = await r.midway(15, r.ned)
    _half_circle(math.dist(halfway[:2], away[:2]), "to the left")
    await off.set_velocity_body(zero)
    await r.sleep(8)


def _half_circle(chord_m: float, flown: str) -> None:
    """5 m/s turning at 30 deg/s is a circle of 9.5 m radius: 7.5 to 8.5 s of it (225 to 255°,
    as ``midway`` reads it) ends 15 to 18 m away, never further than the diameter, where a
    straight flight would be 40 m away.
    """
    diameter_m = 2 * 5.0 / math.radians(30.0)
    check(12.0 < chord_m < diameter_m + 1.0, f"{chord_m:.1f} m flown {flown} in a 9.5 m circle")
