"""The start's frame step: learn where the vehicle's local origin is before anything flies.

PX4 puts the local NED origin where its EKF initialised, ArduPilot at its EKF origin; neither is
the mission map's south-west corner. Before the first setpoint the companion asks for
GPS_GLOBAL_ORIGIN (MAV_CMD_REQUEST_MESSAGE: PX4 and ArduPilot send it only on request or on
change) and HOME_POSITION, waits for them and for both position reports, and lets
``companion.core.local_frame.resolve_frame`` decide. It flies only in a frame that is known,
consistent and puts the vehicle at its start cell; otherwise ``FrameRefused``.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Protocol

from companion.core.grid import Cell
from companion.core.local_frame import FrameProblem, LocalFrame, resolve_frame
from companion.core.mission import Mission
from companion.errors import CompanionError, FrameRefused
from companion.mavlink_facts import MSG_ID_GPS_GLOBAL_ORIGIN, MSG_ID_HOME_POSITION
from companion.protocol.vehicle_state import VehicleState

#: How often the origin and home are asked for again while they have not come (wall seconds).
REQUEST_PERIOD_S = 1.0
#: How long the vehicle has to report its frame (wall seconds; PX4 without a GPS fix has none).
DEFAULT_ORIGIN_TIMEOUT_S = 5.0


class FrameLink(Protocol):
    """What the frame step needs from the vehicle link (``MavlinkLink`` satisfies it)."""

    @property
    def state(self) -> VehicleState:
        """The latest folded vehicle state."""
        ...

    async def wait_for_state(self, predicate: Callable[[VehicleState], bool]) -> VehicleState:
        """Wait until the state satisfies ``predicate``."""
        ...

    async def request_message(self, msgid: int) -> object:
        """MAV_CMD_REQUEST_MESSAGE (acked)."""
        ...

    def set_local_frame(self, frame: LocalFrame) -> None:
        """Convert positions with ``frame`` from now on."""
        ...


def _complete(state: VehicleState) -> bool:
    return not state.frame_evidence().missing()


def _with_origin(state: VehicleState) -> bool:
    return _complete(state) and state.gps_origin is not None


async def _ask(link: FrameLink, msgid: int) -> None:
    # an autopilot that cannot answer (UNSUPPORTED, no ack) may still stream the message
    with contextlib.suppress(CompanionError):
        await link.request_message(msgid)


async def learn_local_frame(
    link: FrameLink,
    mission: Mission,
    start_cell: Cell,
    *,
    timeout_s: float = DEFAULT_ORIGIN_TIMEOUT_S,
    say: Callable[[str], None] = lambda _text: None,
) -> LocalFrame:
    """Learn the vehicle's local frame, check it and the vehicle's place, and adopt it.

    Raises:
        FrameRefused: the frame is not reported within ``timeout_s``, the reports disagree, or
            the vehicle is farther than ``pursuers.start_tolerance_m`` from ``start_cell``.
    """
    # GPS_GLOBAL_ORIGIN is preferred: HOME_POSITION alone is taken once a request period has
    # passed without it (an autopilot may not have the message, or refuse the request)
    home_will_do = False
    try:
        async with asyncio.timeout(timeout_s):
            while not (_with_origin(link.state) or (home_will_do and _complete(link.state))):
                if link.state.gps_origin is None:
                    await _ask(link, MSG_ID_GPS_GLOBAL_ORIGIN)
                if link.state.home is None:
                    await _ask(link, MSG_ID_HOME_POSITION)
                try:
                    async with asyncio.timeout(REQUEST_PERIOD_S):
                        await link.wait_for_state(_with_origin)
                except TimeoutError:
                    home_will_do = True
    except TimeoutError:
        missing = ", no ".join(link.state.frame_evidence().missing())
        raise FrameRefused(
            "origin_unknown",
            f"the vehicle's local origin is unknown: no {missing} within {timeout_s:g} s",
        ) from None
    verdict = resolve_frame(
        mission.frame(),
        link.state.frame_evidence(),
        start_cell,
        mission.pursuers.start_tolerance_m,
    )
    if isinstance(verdict, FrameProblem):
        raise FrameRefused(verdict.kind, verdict.detail)
    link.set_local_frame(verdict)
    say(
        f"local origin from {verdict.source}: {verdict.north_m:+.1f} m N,"
        f" {verdict.east_m:+.1f} m E of the map's south-west corner; at the start cell"
    )
    return verdict
