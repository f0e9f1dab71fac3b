"""``MavlinkLink``: the companion's MAVLink 2 connection to its autopilot, on asyncio.

Thin by design: a ``MavlinkSession`` (``protocol.mavlink_session``) knows what the bytes mean,
a ``Transport`` (``adapters.transports``: UDP, TCP, serial, in memory) moves them, the vehicle
verbs (``set_mode``, ``arm``, ``takeoff`` ..., from ``adapters.vehicle_verbs``) say what to ask,
and the link adds the clock, the tlog, ``command_long`` and one TaskGroup for its background work (heartbeat, watchdog, and any task started with
``start_task``, such as the setpoint streamer). A crashed background task ends the link at once:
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
import math
import time
from collections import Counter
from collections.abc import AsyncIterator, Callable, Coroutine, Sequence
from contextlib import AsyncExitStack
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from companion.adapters.channel import Channel
from companion.adapters.connection_url import Endpoint, parse_connection_url
from companion.adapters.link_commands import LinkCommands
from companion.adapters.mavlink_link_silence import SilenceWatch
from companion.adapters.supervisor import TaskSupervisor
from companion.adapters.tlog import Direction, TlogWriter
from companion.adapters.transport_select import transport_for
from companion.adapters.transports import Receiver, Transport
from companion.adapters.vehicle_verbs import VehicleVerbs
from companion.core.geometry import GridFrame, LocalNED
from companion.core.local_frame import LocalFrame
from companion.errors import (
    ConfigError,
    LinkLost,
    LinkTaskFailed,
    LinkTimeout,
    WrongSysid,
)
from companion.protocol.command_state import CommandDone
from companion.protocol.mavlink_codec import AUTOPILOT_COMPID
from companion.protocol.mavlink_session import (
    Heard,
    LinkEvent,
    LinkStatusChanged,
    MavlinkSession,
    SessionOutput,
    Transmit,
)
from companion.protocol.sensing import TargetSighting
from companion.protocol.source_lock import WireAddress
from companion.protocol.vehicle_state import VehicleState


class MavlinkLink(VehicleVerbs):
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

    def __init__(
        self,
        connection: str | Transport,
        sysid: int,
        *,
        frame: GridFrame | None = None,
        tlog_path: str | Path | None = None,
        heartbeat_period_s: float = 1.0,
        link_timeout_s: float = 3.0,
        silence_timeout_s: float | None = None,
        vehicle_speed: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        event_queue_size: int = 4096,
        signing_key: bytes | None = None,
        learn_frame: bool = False,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ConfigError("connect", "sysid", f"must be 1..254, got {sysid}")
        for name, value in (
            ("heartbeat_period_s", heartbeat_period_s),
            ("link_timeout_s", link_timeout_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError("connect", name, f"must be finite and > 0, got {value}")
        self.endpoint: Endpoint | None = None
        if isinstance(connection, str):
            self.endpoint = parse_connection_url(connection)
            self.transport = transport_for(self.endpoint)
            self.url = connection
        else:
            self.transport = connection
            self.url = connection.name
        self.sysid = sysid
        self.frame = frame
        self.heartbeat_period_s = heartbeat_period_s
        self.link_timeout_s = link_timeout_s
        self.watchdog_period_s = min(0.1, link_timeout_s / 10)
        self._silence: SilenceWatch | None = None
        if silence_timeout_s is not None:
            try:
                self._silence = SilenceWatch(
                    silence_timeout_s, speed=vehicle_speed, tick_s=self.watchdog_period_s
                )
            except ValueError as exc:
                raise ConfigError("connect", "link_timeout_s", str(exc)) from None
            self.watchdog_period_s = min(self.watchdog_period_s, self._silence.timeout_wall_s / 10)
            self._silence.tick_s = self.watchdog_period_s
        self._clock = clock
        self._tlog_path = Path(tlog_path) if tlog_path is not None else None
        self.signing = signing_key is not None
        # Signing timestamps are wall-clock by definition (10 µs since 2015-01-01).
        self._session = MavlinkSession(
            sysid,
            frame=frame,
            link_timeout_s=link_timeout_s,
            signing_key=signing_key,
            unix_s=time.time(),
            now_s=clock(),
            learn_frame=learn_frame,
        )
        self._events: Channel[LinkEvent] = Channel(event_queue_size)
        self._published = self._session.state
        self._state_changed = asyncio.Event()
        self._stack: AsyncExitStack | None = None
        self._tasks = TaskSupervisor(f"mav{sysid}", LinkTaskFailed, self._on_task_failed)
        self._tlog: TlogWriter | None = None
        self._commands = LinkCommands(self._session, self._transmit, self._apply, clock)
        self.drops: Counter[str] = self._session.drops
        self.sent: Counter[str] = Counter()
        #: datagrams (UDP) or reads (TCP, serial) taken in, whatever became of them
        self.received_chunks = 0

    # -- lifetime ------------------------------------------------------------------------------

    async def __aenter__(self) -> Self:
        if self._stack is not None:
            raise RuntimeError("MavlinkLink is not re-entrant")
        # a closed link may be entered again: start from a clean transport and stream
        self._events.reopen()
        stack = AsyncExitStack()
        try:
            if self._tlog_path is not None:
                self._tlog = await stack.enter_async_context(TlogWriter(self._tlog_path))
            receiver = Receiver(self._on_bytes, self._on_transport_lost, self._on_transport_error)
            await self.transport.open(receiver)
            stack.push_async_callback(self.transport.aclose)
            self._session.open(self._clock())
            await self._tasks.open()
        except BaseException:
            await stack.aclose()
            raise
        self._stack = stack
        self.start_task("heartbeat", self._heartbeat_loop())
        self.start_task("watchdog", self._watchdog_loop())
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            await self._tasks.aclose()  # raises a crashed task's LinkTaskFailed
        finally:
            # a waiter that is not being cancelled is told why its command cannot finish
            self._commands.fail_all(LinkLost("link closed while waiting for COMMAND_ACK"))
            self._events.close()
            self._session.close("link closed")
            stack, self._stack = self._stack, None
            if stack is not None:
                await stack.aclose()
            self._tlog = None

    def start_task(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        """Run ``coro`` in the link's TaskGroup until the link closes (or it is cancelled).

        If it raises, the link fails at once: see ``failed``.

        Raises:
            RuntimeError: the link is not open.
        """
        return self._tasks.start(name, coro)

    def _on_task_failed(self, failure: LinkTaskFailed) -> None:
        self._commands.fail_all(failure)
        self._events.close(error=failure)
        self._wake()

    @property
    def failed(self) -> LinkTaskFailed | None:
        """The background-task failure that ended the link, None while all is well."""
        return self._tasks.failure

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

    # -- state and events --------------------------------------------------------------------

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

    def _wake(self) -> None:
        # wake every waiter, then arm a fresh event for the next change
        self._state_changed.set()
        self._state_changed = asyncio.Event()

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

    # -- carrying out the session's outputs ----------------------------------------------------

    def _apply(self, outputs: Sequence[SessionOutput]) -> None:
        for output in outputs:
            if isinstance(output, Transmit):
                self._transmit(output)
            elif isinstance(output, Heard):
                if self._tlog is not None:
                    self._tlog.record(output.packet, Direction.FROM_VEHICLE)
            elif isinstance(output, CommandDone):
                self._commands.resolve(output)
            elif not self._events.send(output):
                self.drops["event_overflow"] += 1
        if self._session.state is not self._published:
            self._published = self._session.state
            self._wake()

    def _transmit(self, transmit: Transmit) -> bool:
        reason = self.transport.send(transmit.packet)
        if reason is not None:
            self.drops[reason] += 1
            return False
        if self._tlog is not None:
            self._tlog.record(transmit.packet, Direction.TO_VEHICLE)
        self.sent[transmit.kind] += 1
        return True

    def _on_bytes(self, data: bytes, source: WireAddress | None) -> bool:
        self.received_chunks += 1
        accepted = self._session.accepted
        now_s = self._clock()
        outputs = self._session.receive(
            data, now_s, datagram=self.transport.datagram, source=source
        )
        heard = self._session.accepted > accepted
        if heard and self._silence is not None:
            outputs = [*outputs, *self._silence_ended(now_s)]
        self._apply(outputs)
        return heard

    def _silence_ended(self, now_s: float) -> list[LinkStatusChanged]:
        """An accepted packet after a silence: the link is back, and a long silence counts as
        an outage even though no heartbeat was missed."""
        assert self._silence is not None
        was_silent = self._silence.silent
        outage_s = self._silence.heard(now_s)
        state = self._session.state
        if state.heartbeats == 0 or self._session.closed_reason is not None:
            return []
        if outage_s is not None:
            # the packet proves the link as a heartbeat would: the next heartbeat's gap is
            # counted from here, so the same silence is not recorded twice
            state = replace(
                state,
                last_outage_end_s=now_s,
                last_outage_s=outage_s / self._silence.speed,
                last_heartbeat_s=now_s,
            )
        revived = was_silent and not state.link_alive
        if revived:
            state = replace(state, link_alive=True)
        self._session.state = state
        return [LinkStatusChanged(True, now_s)] if revived else []

    def _silence_check(self, now_s: float) -> list[LinkStatusChanged]:
        if self._silence is None or not self._silence.tick(now_s):
            return []
        state = self._session.state
        if state.heartbeats == 0 or not state.link_alive:
            return []
        self._session.state = replace(state, link_alive=False)
        return [LinkStatusChanged(False, now_s)]

    def _on_transport_lost(self, reason: str) -> None:
        self._apply(self._session.transport_lost(reason, self._clock()))

    def _on_transport_error(self, reason: str) -> None:
        self.drops[reason] += 1

    async def _heartbeat_loop(self) -> None:
        while True:
            self._transmit(self._session.heartbeat())
            self._transmit(self._session.timesync_request(self._clock()))
            await asyncio.sleep(self.heartbeat_period_s)

    async def _watchdog_loop(self) -> None:
        while True:
            await asyncio.sleep(self.watchdog_period_s)
            now_s = self._clock()
            self._apply([*self._silence_check(now_s), *self._session.poll(now_s)])

    # -- send path ---------------------------------------------------------------------------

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

    # -- commands ----------------------------------------------------------------------------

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
