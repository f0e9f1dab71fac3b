"""``MavlinkLink``: the companion's MAVLink 2 connection to its autopilot, on asyncio.

Thin by design: a ``MavlinkSession`` (``protocol.mavlink_session``) knows what the bytes mean,
a ``Transport`` (``adapters.transports``: UDP, TCP, serial, in memory) moves them, the vehicle
verbs (``set_mode``, ``arm``, ``takeoff`` ..., from ``adapters.vehicle_verbs``) say what to ask,
and the link adds the clock, the tlog, ``command_long`` and one TaskGroup for its background
work (heartbeat, watchdog, and any task started with ``start_task``, such as the setpoint
streamer; that machinery is ``adapters.mavlink_link_io.LinkIO``). A crashed background task
ends the link at once:
the task that entered the link is cancelled, every waiter gets ``LinkTaskFailed`` naming the
task and the cause, and leaving the ``async with`` raises it.

Typical use by a composition root::

    async with MavlinkLink("udpin:127.0.0.1:14541", sysid=2, frame=mission.frame(),
                           tlog_path=run_dir / "uav2.tlog") as link:
        state = await link.wait_heartbeat(timeout_s=10)
        await link.set_message_interval(MSG_ID_LOCAL_POSITION_NED, 10)
        async with SetpointStreamer(link, follower):
            ...

or over any transport, e.g. in one process with a fake autopilot on the other end::

    companion_end, autopilot_end = memory_pair()
    async with MavlinkLink(companion_end, sysid=2) as link: ...
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Sequence

from companion.adapters.mavlink_link_io import LinkIO
from companion.adapters.vehicle_verbs import VehicleVerbs
from companion.core.geometry import LocalNED
from companion.core.local_frame import LocalFrame
from companion.errors import (
    LinkTimeout,
    WrongSysid,
)
from companion.protocol.command_state import CommandDone
from companion.protocol.mavlink_codec import AUTOPILOT_COMPID
from companion.protocol.mavlink_session import (
    LinkEvent,
)
from companion.protocol.sensing import TargetSighting
from companion.protocol.source_lock import WireAddress
from companion.protocol.vehicle_state import VehicleState


class MavlinkLink(LinkIO, VehicleVerbs):
    """Async context manager for one autopilot link.

    Args:
        connection: a connection URL (see ``parse_connection_url``) or a ``Transport``.
        sysid: the vehicle's system id S; we send as S/191 and obey only S/1, and on UDP only
            the address S/1 first spoke from (``protocol.source_lock``; the rest is counted).
        frame: the mission frame, needed to turn OBSTACLE_DISTANCE and ADSB_VEHICLE into cells
            and to refuse off-map setpoints; without it those messages are only folded/counted.
        tlog_path: where to write the two-direction tlog; None = no tlog.
        heartbeat_period_s: our heartbeat period (1 Hz per the contract).
        link_timeout_s: autopilot heartbeat silence after which the link counts as lost.
        silence_timeout_s: silence of every kind of packet (vehicle seconds, our own loop lag
            left out: ``mavlink_link_silence``) after which the link counts as lost, sooner
            than the heartbeat can tell; the packet that ends it brings the link back, and a
            silence of ``mavlink_link_silence.OUTAGE_S`` or more is recorded as an outage
            (``VehicleState.last_outage_end_s``). None: the heartbeat rule only.
        vehicle_speed: vehicle seconds per wall second (the simulation speed; 1 for real).
        clock: monotonic time source for state times and command deadlines.
        event_queue_size: bound of the sensing-event queue (oldest dropped when full, counted).
        learn_frame: the session adopts the vehicle's local frame as soon as the vehicle
            reports it, and ignores obstacle scans until then (``MavlinkSession``).
        signing_key: a 32-byte MAVLink 2 signing key: everything we send is signed, and only
            packets signed with it are accepted (``unsigned`` / ``bad_signature`` drops).

    Attributes:
        drops: everything dropped, by reason (decoder, sensing conversions, sends, queue).
        sent: packets sent, by message type.
        received_chunks: datagrams (or stream reads) received, good or bad.
    """

    @property
    def locked_address(self) -> WireAddress | None:
        """The UDP address the autopilot is locked onto (``protocol.source_lock``), if any."""
        return self._session.locked_address

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound local (host, port), e.g. to learn the port of ``udpin:127.0.0.1:0``."""
        address = self.transport.local_address
        if address is None:
            raise RuntimeError("link is not open")
        return address

    @property
    def state(self) -> VehicleState:
        """The latest folded vehicle state."""
        return self._session.state

    @property
    def round_trip_s(self) -> float:
        """The radio's smoothed round trip (wall seconds, TIMESYNC), 0 before a reply."""
        return self._session.round_trip.smoothed_s

    def position_age_s(self) -> float | None:
        """Wall seconds since the latest LOCAL_POSITION_NED arrived, None before one."""
        received_s = self._session.position_received_s
        return None if received_s is None else self._clock() - received_s

    @property
    def latest_sighting(self) -> TargetSighting | None:
        """The most recent ADSB target sighting (latest wins)."""
        return self._session.latest_sighting

    @property
    def elapsed_ms(self) -> int:
        """Milliseconds since the link opened (our ``time_boot_ms``)."""
        return self._session.elapsed_ms(self._clock())

    async def wait_for_state(self, predicate: Callable[[VehicleState], bool]) -> VehicleState:
        """Wait until the state satisfies ``predicate`` (wrap in ``asyncio.timeout``).

        Raises:
            LinkTaskFailed: a background task of the link crashed.
        """
        while True:
            if self._tasks.failure is not None:
                raise self._tasks.failure
            if predicate(self._session.state):
                return self._session.state
            await self._state_changed.wait()

    async def wait_heartbeat(self, timeout_s: float = 10.0) -> VehicleState:
        """Wait for the autopilot's HEARTBEAT; the state then has its flavour.

        Raises:
            WrongSysid: none within ``timeout_s``, but autopilots of other sysids spoke.
            LinkTimeout: none within ``timeout_s``.
        """
        try:
            async with asyncio.timeout(timeout_s):
                return await self.wait_for_state(lambda s: s.heartbeats > 0 and s.link_alive)
        except TimeoutError:
            heard = [sysid for sysid, _ in self._session.other_autopilots.most_common()]
            if heard:
                raise WrongSysid(self.sysid, heard, self.url, timeout_s) from None
            raise LinkTimeout("HEARTBEAT", timeout_s) from None

    @property
    def local_frame(self) -> LocalFrame:
        """Where the vehicle's local origin lies in the map frame."""
        return self._session.local_frame

    def set_local_frame(self, frame: LocalFrame) -> None:
        """Convert positions with ``frame`` from now on (``MavlinkSession.set_local_frame``)."""
        self._session.set_local_frame(frame)
        self._published = self._session.state
        self._wake()

    def events(self) -> AsyncIterator[LinkEvent]:
        """Sensing and link events in arrival order (one consumer); ends when the link closes.

        Raises ``LinkTaskFailed`` (from the iteration) if a background task crashed.
        """
        return self._events

    def raise_if_lost(self) -> None:
        """Raise if a background task crashed, the heartbeat timed out or the transport closed.

        Raises:
            LinkTaskFailed: a background task crashed.
            LinkLost: no heartbeat for ``link_timeout_s``, or the transport is gone.
        """
        if self._tasks.failure is not None:
            raise self._tasks.failure
        lost = self._session.lost_error()
        if lost is not None:
            raise lost

    def send_position_target(
        self, position: LocalNED, velocity_ned: tuple[float, float, float] | None = None
    ) -> bool:
        """Send one SET_POSITION_TARGET_LOCAL_NED to the vehicle: the position, with the velocity
        as feed-forward when given.

        The last line of defence: a non-finite position, or one off the map when the link has a
        frame, is counted (``drops["setpoint_refused"]``) and not sent.

        Returns:
            Whether the packet went out.
        """
        transmit = self._session.position_target(position, self._clock(), velocity_ned)
        return transmit is not None and self._transmit(transmit)

    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 0.5,
        retries: int = 3,
        target_component: int = AUTOPILOT_COMPID,
    ) -> CommandDone:
        """Send a COMMAND_LONG and wait for its COMMAND_ACK, resending on silence.

        Args:
            command: MAV_CMD id.
            params: up to seven params (missing ones are 0).
            timeout_s: wait per attempt.
            retries: resends (confirmation 1, 2, ...) after the first attempt.
            target_component: usually the autopilot (1).

        Returns:
            The ACCEPTED outcome (attempts, time waited).

        Raises:
            CommandRejected: the ack carried another MAV_RESULT.
            LinkTimeout: no final ack after all attempts.
            LinkTaskFailed: a background task of the link crashed while this command was in
                flight. A command sent after the failure still goes out, so the shutdown can
                ask for HOLD or LAND.
            ValueError: bad timeout/retries/params.
        """
        return await self._commands.run(
            command,
            params,
            timeout_s=timeout_s,
            retries=retries,
            target_component=target_component,
        )
