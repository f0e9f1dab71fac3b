"""What the flight needs from the outside, as protocols: the vehicle link, the setpoint
stream and the clock.

The flight never builds its own I/O: the composition root hands it a ``MavlinkLink`` (over UDP,
TCP, serial or an in-memory pair), a ``SetpointStreamer`` and a clock. Tests hand it the same
classes over an in-memory pair, with the loop's clock fast-forwarded.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Protocol

from companion.mavlink_facts import FlightMode
from companion.protocol.mavlink_session import LinkEvent
from companion.protocol.vehicle_state import VehicleState


class VehicleLink(Protocol):
    """The vehicle verbs and state the flight uses (``MavlinkLink`` satisfies it)."""

    @property
    def state(self) -> VehicleState:
        """The latest folded vehicle state."""
        ...

    def position_age_s(self) -> float | None:
        """Wall seconds since the state's position arrived, None before one."""
        ...

    async def wait_for_state(self, predicate: Callable[[VehicleState], bool]) -> VehicleState:
        """Wait until the state satisfies ``predicate``."""
        ...

    async def wait_for_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> VehicleState:
        """Wait until the autopilot reports ``mode``."""
        ...

    async def set_mode(self, mode: FlightMode) -> object:
        """Ask for a flight mode (acked)."""
        ...

    async def arm(self, arm: bool = True) -> object:
        """Arm (acked)."""
        ...

    async def takeoff(self, altitude_m: float) -> object:
        """NAV_TAKEOFF (ArduPilot; acked)."""
        ...

    async def land(self) -> object:
        """NAV_LAND (acked)."""
        ...

    async def change_speed(self, ground_speed_mps: float) -> object:
        """DO_CHANGE_SPEED to a ground speed (acked)."""
        ...


class EventLink(VehicleLink, Protocol):
    """A vehicle link that also reports sensing and status events."""

    def events(self) -> AsyncIterator[LinkEvent]:
        """Sensing and status events, in order."""
        ...


class Streamer(Protocol):
    """The setpoint stream (``SetpointStreamer`` satisfies it)."""

    @property
    def last_stall(self) -> tuple[float, float] | None:
        """``(end time, wall seconds)`` of the stream's last stall."""
        ...

    @property
    def recent_stalls(self) -> Iterable[tuple[float, float]]:
        """The stream's last few stalls, each as ``last_stall``."""
        ...

    def hold(self) -> None:
        """Stop at the current position."""
        ...

    def set_waypoints(
        self, points: Iterable[tuple[float, float]], *, stop_at_end: bool = False
    ) -> None:
        """Fly through these grid points, in order (``stop_at_end``: brake to a stop at the
        last one rather than meet the goal's speed there)."""
        ...


class Clock(Protocol):
    """Monotonic time in seconds and a sleep on the same clock."""

    def now(self) -> float:
        """The current time, seconds."""
        ...

    async def sleep(self, seconds: float) -> None:
        """Sleep this long on this clock."""
        ...


class LoopClock:
    """The running event loop's clock: what the companion uses live, and what a test's
    fast-forwarded loop drives in virtual time."""

    def now(self) -> float:
        return asyncio.get_running_loop().time()

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, seconds))
