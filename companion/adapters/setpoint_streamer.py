"""``SetpointStreamer``: streams the current position setpoint at a fixed rate.

The stream runs on its own task, independent of the behaviour-tree tick: PX4 leaves OFFBOARD
after ``COM_OF_LOSS_T`` (1 s) without setpoints, whatever the planner is doing. The task runs in
the link's TaskGroup, so a streamer that crashes ends the flight at once instead of being
noticed at shutdown. The rate is in
simulated time, so ``speed=10`` streams ten times as fast on the wall clock. What to send comes
from a ``WaypointFollower``, which never yields a non-finite or off-map point: what its guard
drops is counted (result.json ``options.setpoint_guard``) and logged, at most one line per
``DROP_LOG_INTERVAL_S`` so a planner emitting garbage every cycle cannot flood the log.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Coroutine, Iterable, Sequence
from types import TracebackType
from typing import Any, Protocol, Self

from companion.adapters.tasks import cancel_and_wait
from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.link_delay import carrot_lead_s
from companion.core.pace import LOOKAHEAD_S
from companion.protocol.setpoint import Point, SetpointChoice, WaypointFollower
from companion.protocol.vehicle_state import VehicleState

log = logging.getLogger(__name__)

#: At most one log line per this many wall seconds about dropped setpoints (with the count since).
DROP_LOG_INTERVAL_S = 5.0


class SetpointSink(Protocol):
    """What the streamer needs from a link (``MavlinkLink`` satisfies it)."""

    @property
    def state(self) -> VehicleState:
        """The latest vehicle state."""
        ...

    def send_position_target(
        self, position: LocalNED, velocity_ned: tuple[float, float, float] | None = None
    ) -> bool:
        """Send one setpoint (with its velocity feed-forward); False if refused or not sent."""
        ...

    def start_task(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        """Run ``coro`` under the link's supervision (a crash fails the link)."""
        ...

    @property
    def round_trip_s(self) -> float:
        """The radio's round trip (wall seconds), 0 if unknown."""
        ...

    def position_age_s(self) -> float | None:
        """Wall seconds since the state's position arrived, None if unknown."""
        ...


#: A gap between two sends this many stream periods long counts as a stall.
STALL_PERIODS = 5
#: Stalls kept for the failsafe rules, which look once per tick: a loaded process stalls in
#: bursts, and a short gap must not hide the long one before it.
RECENT_STALLS = 16


class SetpointStreamer:
    """Async context manager owning the setpoint task.

    Args:
        link: where setpoints go and where the vehicle's position comes from.
        follower: the waypoint queue and guard.
        rate_hz: stream rate in simulated time (>= 10 per the contract; PX4 needs > 2).
        speed: simulation speed factor; the wall rate is ``rate_hz * speed``.
        wall_clock: monotonic seconds, for rate-limiting the drop log.

    Attributes:
        sent: setpoints handed to the link and sent.
        last_choice: the follower's last decision.
        recent_stalls: the last ``RECENT_STALLS`` stalls, oldest first, each as ``last_stall``.
    """

    def __init__(
        self,
        link: SetpointSink,
        follower: WaypointFollower,
        *,
        rate_hz: float = 15.0,
        speed: float = 1.0,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz >= 10.0):
            raise ValueError(f"rate_hz must be >= 10, got {rate_hz}")
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be > 0, got {speed}")
        self.link = link
        self.follower = follower
        self.speed = speed
        self.period_s = 1.0 / (rate_hz * speed)
        self.sent = 0
        self.last_choice: SetpointChoice | None = None
        #: ``(loop time it ended, wall seconds)`` of the last gap between sends over
        #: ``STALL_PERIODS`` periods: a stalled process, which PX4 may have timed out
        self.last_stall: tuple[float, float] | None = None
        self.recent_stalls: deque[tuple[float, float]] = deque(maxlen=RECENT_STALLS)
        self._task: asyncio.Task[None] | None = None
        self._wall_clock = wall_clock
        self._drops_logged = 0
        self._drop_logged_at_s = -math.inf

    def set_waypoints(self, points: Iterable[Point], *, stop_at_end: bool = False) -> None:
        """Fly through these continuous grid points (cells), in order (``stop_at_end``: brake
        to a stop at the last); while streaming, the first of them goes out now rather than at
        the next slot (up to a period later), so a decision reaches the autopilot in the time it
        took to make."""
        self.follower.set_waypoints(points, stop_at_end=stop_at_end)
        if self._task is not None:
            self.step()

    def set_path(self, cells: Sequence[Cell]) -> None:
        """Fly through the centres of these path cells."""
        self.follower.set_path(cells)

    def hold(self) -> None:
        """Stop at the current position."""
        self.follower.hold()

    @property
    def dropped_invalid(self) -> int:
        """Setpoints the guard refused."""
        return self.follower.dropped_invalid

    def guard_counts(self) -> dict[str, int]:
        """The guard's counters: setpoints dropped (non-finite, off the map) and fenced in."""
        return {"dropped_invalid": self.follower.dropped_invalid, "fenced": self.follower.fenced}

    def step(self) -> SetpointChoice:
        """One streaming cycle: choose and send (public for deterministic tests)."""
        lead_s = carrot_lead_s(
            LOOKAHEAD_S, self.link.position_age_s(), self.link.round_trip_s, self.speed
        )
        choice = self.follower.next_setpoint(self.link.state.position_ned, lead_s)
        self.last_choice = choice
        if self.follower.dropped_invalid > self._drops_logged:
            self._log_drops(self._wall_clock())
        if choice.position is not None and self.link.send_position_target(
            choice.position, choice.velocity_ned
        ):
            self.sent += 1
        return choice

    def _log_drops(self, now_s: float) -> None:
        if now_s - self._drop_logged_at_s < DROP_LOG_INTERVAL_S:
            return
        dropped = self.follower.dropped_invalid
        log.warning(
            "setpoint guard dropped %d setpoint(s) (non-finite or off the map; %d in all), "
            "holding the last valid one",
            dropped - self._drops_logged,
            dropped,
        )
        self._drops_logged = dropped
        self._drop_logged_at_s = now_s

    async def run(self) -> None:
        """Stream forever (for callers that prefer their own TaskGroup to ``async with``)."""
        loop = asyncio.get_running_loop()
        next_s = loop.time()
        sent_at: float | None = None
        while True:
            self.step()
            now = loop.time()
            if sent_at is not None and now - sent_at > STALL_PERIODS * self.period_s:
                self.last_stall = (now, now - sent_at)
                self.recent_stalls.append(self.last_stall)
            sent_at = now
            next_s += self.period_s
            delay_s = next_s - loop.time()
            if delay_s < -self.period_s:
                # fell behind (a stalled loop): restart the schedule instead of bursting
                next_s = loop.time()
                delay_s = 0.0
            await asyncio.sleep(max(0.0, delay_s))

    async def __aenter__(self) -> Self:
        if self._task is not None:
            raise RuntimeError("SetpointStreamer is not re-entrant")
        self._task = self.link.start_task("setpoint streamer", self.run())
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        task, self._task = self._task, None
        if task is None:
            return
        await cancel_and_wait(task)
        failure = None if task.cancelled() else task.exception()
        if failure is not None and exc is None:
            raise failure
