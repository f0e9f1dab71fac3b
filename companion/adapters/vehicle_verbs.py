"""The vehicle verbs: what the companion asks of its autopilot, in the flavour's own terms.

``VehicleVerbs`` is the half of ``MavlinkLink`` that says *what* to send (DO_SET_MODE for
OFFBOARD on PX4, GUIDED on ArduPilot, ...); the link says *how* (``command_long``: retries,
acks, timeouts) and knows the state the verbs read.
"""

from __future__ import annotations

import asyncio
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

from companion.errors import LinkError, LinkTimeout
from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from companion.protocol.command_state import CommandDone
from companion.protocol.commands import (
    CommandSpec,
    arm_command,
    change_speed_command,
    land_command,
    message_interval_command,
    request_message_command,
    set_mode_command,
    takeoff_command,
)
from companion.protocol.mavlink_codec import AUTOPILOT_COMPID
from companion.protocol.vehicle_state import VehicleState


class VehicleVerbs(ABC):
    """Mode changes, arming, take-off, landing and telemetry rates over ``command_long``."""

    @property
    @abstractmethod
    def state(self) -> VehicleState:
        """The latest vehicle state."""

    @abstractmethod
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 0.5,
        retries: int = 3,
        target_component: int = AUTOPILOT_COMPID,
    ) -> CommandDone:
        """Send a COMMAND_LONG and wait for its ACCEPTED ack (see ``MavlinkLink``)."""

    @abstractmethod
    async def wait_for_state(self, predicate: Callable[[VehicleState], bool]) -> VehicleState:
        """Wait until the state satisfies ``predicate``."""

    async def wait_for_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> VehicleState:
        """Wait until HEARTBEAT shows ``mode`` for the vehicle's flavour.

        Raises:
            LinkTimeout: the mode did not appear in time.
        """
        wanted = custom_mode_for(self._flavour(), mode)
        try:
            async with asyncio.timeout(timeout_s):
                return await self.wait_for_state(lambda s: s.custom_mode == wanted)
        except TimeoutError:
            raise LinkTimeout(f"mode {mode.value}", timeout_s) from None

    async def run_command(self, spec: CommandSpec, **options: float) -> CommandDone:
        """``command_long`` for a ``CommandSpec`` from ``protocol.commands``."""
        timeout_s = float(options.get("timeout_s", 0.5))
        retries = int(options.get("retries", 3))
        return await self.command_long(
            spec.command, spec.params, timeout_s=timeout_s, retries=retries
        )

    async def set_message_interval(self, msgid: int, rate_hz: float) -> CommandDone:
        """MAV_CMD_SET_MESSAGE_INTERVAL (``rate_hz <= 0`` disables the message)."""
        return await self.run_command(message_interval_command(msgid, rate_hz))

    async def request_message(self, msgid: int) -> CommandDone:
        """MAV_CMD_REQUEST_MESSAGE (the message itself arrives as telemetry)."""
        return await self.run_command(request_message_command(msgid))

    def _flavour(self) -> Flavour:
        flavour = self.state.flavour
        if flavour is Flavour.UNKNOWN:
            raise LinkError("autopilot flavour unknown: wait_heartbeat() first")
        return flavour

    async def set_mode(self, mode: FlightMode) -> CommandDone:
        """DO_SET_MODE to OFFBOARD (PX4) / GUIDED (ArduPilot), HOLD, LAND or RTL."""
        return await self.run_command(set_mode_command(self._flavour(), mode, self.state.armed))

    async def arm(self, arm: bool = True) -> CommandDone:
        """COMPONENT_ARM_DISARM."""
        return await self.run_command(arm_command(self._flavour(), arm))

    async def takeoff(self, altitude_m: float) -> CommandDone:
        """NAV_TAKEOFF to ``altitude_m`` above home."""
        home = self.state.home
        return await self.run_command(
            takeoff_command(self._flavour(), altitude_m, None if home is None else home.alt_m)
        )

    async def land(self) -> CommandDone:
        """NAV_LAND."""
        return await self.run_command(land_command(self._flavour()))

    async def change_speed(self, ground_speed_mps: float) -> CommandDone:
        """DO_CHANGE_SPEED to a ground speed."""
        return await self.run_command(change_speed_command(self._flavour(), ground_speed_mps))
