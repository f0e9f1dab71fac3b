"""``LinkIO``: the machinery under ``MavlinkLink``.

The transport and its receiver, the session's outputs carried out in order (packets sent and
logged, command acks resolved, events queued, waiters woken), the silence watch, and one
supervised TaskGroup for the link's background work (heartbeat, watchdog, ``start_task``).
``MavlinkLink`` (``adapters.mavlink_link``) adds the public face on top: the vehicle's state,
waiting for it, events, setpoints and commands.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import Counter
from collections.abc import Callable, Coroutine, Sequence
from contextlib import AsyncExitStack
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from companion.adapters.channel import Channel
from companion.adapters.connection_url import Endpoint, parse_connection_url
from companion.adapters.link_commands import LinkCommands
from companion.adapters.mavlink_link_silence import (
    SilenceWatch,
    after_packet,
    after_tick,
    watch_for_link,
)
from companion.adapters.supervisor import TaskSupervisor
from companion.adapters.tlog import Direction, TlogWriter
from companion.adapters.transport_select import transport_for
from companion.adapters.transports import Receiver, Transport
from companion.core.geometry import GridFrame
from companion.errors import (
    ConfigError,
    LinkLost,
    LinkTaskFailed,
)
from companion.protocol.command_state import CommandDone
from companion.protocol.mavlink_session import (
    Heard,
    LinkEvent,
    LinkStatusChanged,
    MavlinkSession,
    SessionOutput,
    Transmit,
)
from companion.protocol.source_lock import WireAddress


class LinkIO:
    """The link's machinery; the arguments are ``MavlinkLink``'s (documented there)."""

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
                self._silence, self.watchdog_period_s = watch_for_link(
                    silence_timeout_s, speed=vehicle_speed, watchdog_period_s=self.watchdog_period_s
                )
            except ValueError as exc:
                raise ConfigError("connect", "link_timeout_s", str(exc)) from None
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

    def _wake(self) -> None:
        # wake every waiter, then arm a fresh event for the next change
        self._state_changed.set()
        self._state_changed = asyncio.Event()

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
        assert self._silence is not None
        closed = self._session.closed_reason is not None
        self._session.state, revived = after_packet(
            self._silence, self._session.state, now_s, closed=closed
        )
        return [LinkStatusChanged(True, now_s)] if revived else []

    def _silence_check(self, now_s: float) -> list[LinkStatusChanged]:
        if self._silence is None:
            return []
        lost = after_tick(self._silence, self._session.state, now_s)
        if lost is None:
            return []
        self._session.state = lost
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
