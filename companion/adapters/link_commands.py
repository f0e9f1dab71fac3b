"""The commands a ``MavlinkLink`` has in flight: one waiter per command, resends on silence.

The session (``protocol.mavlink_session``) keeps each command's protocol state (attempts,
deadlines, the ack that ends it); this module adds what needs the event loop: a future per
command for its caller, the lock that keeps one of each command in flight (the MAVLink command
protocol allows no more), and the wait that polls the session at each resend deadline.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Sequence

from companion.errors import CommandRejected, LinkTimeout
from companion.protocol.command_state import CommandDone, CommandKey, CommandPhase
from companion.protocol.commands import result_name
from companion.protocol.mavlink_session import MavlinkSession, SessionOutput, Transmit

__all__ = ["LinkCommands"]


class LinkCommands:
    """The command waiters of one link.

    Args:
        session: the link's session (the protocol state of every command).
        transmit: sends one packet (the link's transmit: transport, tlog, counters).
        apply: carries out session outputs (resends; acks come back through ``resolve``).
        clock: the link's monotonic clock.
    """

    def __init__(
        self,
        session: MavlinkSession,
        transmit: Callable[[Transmit], bool],
        apply: Callable[[Sequence[SessionOutput]], None],
        clock: Callable[[], float],
    ) -> None:
        self._session = session
        self._transmit = transmit
        self._apply = apply
        self._clock = clock
        self._futures: dict[CommandKey, asyncio.Future[CommandDone]] = {}
        self._locks: dict[CommandKey, asyncio.Lock] = {}

    def resolve(self, done: CommandDone) -> None:
        """A command finished (acked, rejected or timed out): wake its caller."""
        future = self._futures.get(done.key)
        if future is not None and not future.done():
            future.set_result(done)

    def fail_all(self, error: BaseException) -> None:
        """Every command in flight ends with ``error`` (the link failed or closed)."""
        for future in self._futures.values():
            if not future.done():
                future.set_exception(error)

    async def run(
        self,
        command: int,
        params: Sequence[float],
        *,
        timeout_s: float,
        retries: int,
        target_component: int,
    ) -> CommandDone:
        """Send one COMMAND_LONG and wait for its final ack (see ``MavlinkLink.command_long``).

        Raises:
            CommandRejected: the ack carried another MAV_RESULT.
            LinkTimeout: no final ack after all attempts.
            ValueError: more than seven params.
        """
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        key = self._session.command_key(command, target_component)
        lock = self._locks.setdefault(key, asyncio.Lock())
        async with lock:
            future: asyncio.Future[CommandDone] = asyncio.get_running_loop().create_future()
            transmit = self._session.start_command(
                command,
                params,
                self._clock(),
                timeout_s=timeout_s,
                retries=retries,
                target_component=target_component,
            )
            self._futures[key] = future
            try:
                self._transmit(transmit)
                while not future.done():
                    deadline = self._session.command_deadline_s(key)
                    delay = 0.0 if deadline is None else max(0.0, deadline - self._clock())
                    await asyncio.wait({future}, timeout=delay)
                    if not future.done():
                        self._apply(self._session.poll_commands(self._clock()))
                done = future.result()
            finally:
                self._session.cancel_command(key)
                self._futures.pop(key, None)
        if done.phase is CommandPhase.ACCEPTED:
            return done
        if done.phase is CommandPhase.REJECTED and done.result is not None:
            raise CommandRejected(command, done.result, result_name(done.result))
        raise LinkTimeout(f"COMMAND_LONG {command} ({done.attempts} attempts)", done.waited_s)
