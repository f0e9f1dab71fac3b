"""The flight's fixed sequences: take-off, taking OFFBOARD back, and the finish.

PX4's offboard rules shape all three: setpoints must stream for more than a second before
OFFBOARD is accepted (counted in simulated time, so ``1.3 / speed`` wall seconds), PX4 climbs to
the offboard setpoint while ArduPilot needs ``NAV_TAKEOFF`` in GUIDED, and the companion never
lands a vehicle that someone else has taken, that lost its link or that is already down.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field

from companion.errors import CompanionError
from companion.flight.failsafe import MAX_FAILSAFE_REENGAGEMENTS, is_offboard_loss_text
from companion.flight.ports import Clock, Streamer, VehicleLink
from companion.mavlink_facts import Flavour, FlightMode, LandedState, custom_mode_for
from companion.protocol.vehicle_state import VehicleState

#: Setpoint stream proven before asking for OFFBOARD (simulated seconds; PX4 wants > 1 s).
PROOF_OF_LIFE_SIM_S = 1.3


@dataclass
class Sequencer:
    """Runs the sequences for one vehicle.

    Args:
        link: the vehicle.
        streamer: its setpoint stream.
        clock: the flight's clock.
        speed: simulation speed factor (1 on a real vehicle).
        altitude_m: the mission altitude.
        say: where progress lines go.
        ground_speed_mps: the mission's tracker speed, commanded once in the air (None: none).

    Attributes:
        engaged_at_s: when OFFBOARD was last confirmed (the flight clock), None before take-off.
        climb_reengagements: times OFFBOARD was taken back during the climb.
    """

    link: VehicleLink
    streamer: Streamer
    clock: Clock
    speed: float
    altitude_m: float
    say: Callable[[str], None]
    ground_speed_mps: float | None = None
    engaged_at_s: float | None = field(default=None, init=False)
    climb_reengagements: int = field(default=0, init=False)

    @property
    def mode_timeout_s(self) -> float:
        """How long a mode change may take to show in the heartbeat."""
        return max(3.0, 3.0 / self.speed)

    async def take_off(self) -> int:
        """Stream, switch mode, arm and climb; returns the engaged custom_mode."""
        link = self.link
        self.streamer.hold()
        await self.clock.sleep(PROOF_OF_LIFE_SIM_S / self.speed)
        flavour = link.state.flavour
        await link.set_mode(FlightMode.OFFBOARD)
        state = await link.wait_for_mode(FlightMode.OFFBOARD, timeout_s=self.mode_timeout_s)
        engaged = state.custom_mode
        self.engaged_at_s = self.clock.now()
        await link.arm()
        if flavour is Flavour.ARDUPILOT:
            await link.takeoff(self.altitude_m)
        self.say(f"armed in {link.state.mode_name}, climbing to {self.altitude_m:g} m")
        await self._climb(engaged, flavour)
        await self.command_speed()
        return engaged

    async def command_speed(self) -> None:
        """DO_CHANGE_SPEED to the mission's tracker speed, best effort: the setpoints' velocity
        feed-forward carries the speed too (PX4 applies DO_CHANGE_SPEED in its auto modes only,
        ArduPilot in GUIDED), so a refusal is reported, not fatal."""
        if self.ground_speed_mps is None:
            return
        try:
            await self.link.change_speed(self.ground_speed_mps)
        except (CompanionError, TimeoutError) as exc:
            self.say(f"ground speed {self.ground_speed_mps:g} m/s not accepted: {exc}")

    async def _climb(self, engaged: int, flavour: Flavour) -> None:
        """Up to 90 % of the mission altitude. A Hold the autopilot announced as its offboard-loss
        failsafe (a stalled stream in the climb) is re-engaged, as in the chase, a bounded
        number of times; any other mode change is left alone and the climb times out."""
        floor_m = 0.9 * self.altitude_m
        hold = None if flavour is Flavour.UNKNOWN else custom_mode_for(flavour, FlightMode.HOLD)

        def reached(st: VehicleState) -> bool:
            return st.position_ned is not None and -st.position_ned.down_m >= floor_m

        def announced_hold(st: VehicleState) -> bool:
            return (
                st.armed
                and hold is not None
                and st.custom_mode == hold
                and st.last_statustext is not None
                and is_offboard_loss_text(st.last_statustext)
            )

        async with asyncio.timeout(4.0 + 3.0 * self.altitude_m / self.speed):
            while True:
                if self.climb_reengagements >= MAX_FAILSAFE_REENGAGEMENTS:
                    await self.link.wait_for_state(reached)
                    return
                state = await self.link.wait_for_state(lambda st: reached(st) or announced_hold(st))
                if reached(state):
                    return
                self.climb_reengagements += 1
                await self.reengage(engaged)

    async def reengage(self, engaged_mode: int) -> bool:
        """Take OFFBOARD back after an offboard-loss Hold: hold, prove the stream, switch."""
        self.say(
            f"vehicle in {self.link.state.mode_name} after an offboard loss: taking OFFBOARD back"
        )
        self.streamer.hold()
        await self.clock.sleep(PROOF_OF_LIFE_SIM_S / self.speed)
        try:
            await self.link.set_mode(FlightMode.OFFBOARD)
            state = await self.link.wait_for_mode(
                FlightMode.OFFBOARD, timeout_s=self.mode_timeout_s
            )
        except (CompanionError, TimeoutError) as exc:
            self.say(f"could not take OFFBOARD back: {exc}")
            return False
        if state.custom_mode != engaged_mode:
            return False
        self.engaged_at_s = self.clock.now()
        self.say("OFFBOARD again: tracking")
        return True

    async def hold_now(self) -> None:
        """Interrupted: hold where we are, best effort, before the links close.

        A second signal or a silent autopilot must not stop the shutdown itself.
        """
        self.streamer.hold()
        with contextlib.suppress(CompanionError, TimeoutError, asyncio.CancelledError):
            async with asyncio.timeout(0.7):
                await self.link.set_mode(FlightMode.HOLD)

    async def finish(self, *, mode_taken: bool, tick_wall_s: float) -> None:
        """Hold, then land, unless someone else has the vehicle or it is already down."""
        self.streamer.hold()
        state = self.link.state
        if mode_taken or not state.link_alive or not state.armed:
            return
        await self.clock.sleep(min(1.0, 2 * tick_wall_s))
        try:
            await self.link.land()
            self.say("landing")
            async with asyncio.timeout(5.0 + 3.0 * self.altitude_m / self.speed):
                await self.link.wait_for_state(
                    lambda st: st.landed_state is LandedState.ON_GROUND or not st.link_alive
                )
        except (CompanionError, TimeoutError) as exc:
            self.say(f"landing not confirmed: {exc}")
