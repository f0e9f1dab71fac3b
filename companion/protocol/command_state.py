"""COMMAND_LONG / COMMAND_ACK bookkeeping as a pure state machine (MAVLink command protocol).

One command per (command id, target system, target component) may be in flight, as the MAVLink
command protocol expects. Each attempt waits ``timeout_s``; a resend carries an incremented
``confirmation`` so the autopilot can tell a retry from a new command. An IN_PROGRESS ack stops
the resends (the vehicle has the command) and extends the deadline. The adapter owns the clock
and the socket: it calls ``start``/``on_ack``/``poll`` with the time and sends what comes back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from companion.mavlink_facts import MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS

CommandKey = tuple[int, int, int]  # (command, target_system, target_component)


class CommandPhase(Enum):
    """Where a command is in its life."""

    WAITING = "waiting"  # sent, no ack yet
    IN_PROGRESS = "in_progress"  # IN_PROGRESS ack seen; no more resends
    ACCEPTED = "accepted"
    REJECTED = "rejected"
    TIMED_OUT = "timed_out"


@dataclass(frozen=True, slots=True)
class SendCommand:
    """Action: put this COMMAND_LONG on the wire."""

    command: int
    target_system: int
    target_component: int
    confirmation: int
    params: tuple[float, ...]

    @property
    def key(self) -> CommandKey:
        """The in-flight key of this command."""
        return (self.command, self.target_system, self.target_component)


@dataclass(frozen=True, slots=True)
class CommandDone:
    """Outcome: the command finished.

    Attributes:
        command: the MAV_CMD id.
        key: the in-flight key.
        phase: ACCEPTED, REJECTED or TIMED_OUT.
        result: the final MAV_RESULT, None on timeout.
        attempts: how many times it was sent.
        waited_s: time from the first send to the outcome.
    """

    command: int
    key: CommandKey
    phase: CommandPhase
    result: int | None
    attempts: int
    waited_s: float


@dataclass(slots=True)
class _Pending:
    send: SendCommand
    attempts_left: int
    timeout_s: float
    progress_timeout_s: float
    started_s: float
    deadline_s: float
    attempts: int = 1
    phase: CommandPhase = CommandPhase.WAITING


class CommandTracker:
    """The set of commands in flight, driven by ``start``, ``on_ack`` and ``poll``."""

    def __init__(self) -> None:
        self._pending: dict[CommandKey, _Pending] = {}

    def start(
        self,
        command: int,
        params: Sequence[float],
        target_system: int,
        target_component: int,
        now_s: float,
        timeout_s: float,
        retries: int,
        progress_timeout_s: float | None = None,
    ) -> SendCommand:
        """Register a new command and return its first send.

        Args:
            command: MAV_CMD id.
            params: the seven COMMAND_LONG params.
            target_system: the vehicle's sysid.
            target_component: the vehicle's compid.
            now_s: current time.
            timeout_s: wait per attempt, > 0.
            retries: resends after the first attempt, >= 0.
            progress_timeout_s: how long an IN_PROGRESS ack extends the wait (default: the
                whole retry budget, ``timeout_s * (retries + 1)``).

        Raises:
            ValueError: bad timeout/retries/params, or the same command is already in flight.
        """
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be finite and > 0, got {timeout_s}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        if len(params) != 7:
            raise ValueError(f"COMMAND_LONG takes 7 params, got {len(params)}")
        key = (command, target_system, target_component)
        if key in self._pending:
            raise ValueError(f"command {command} to {target_system}/{target_component} in flight")
        progress = timeout_s * (retries + 1) if progress_timeout_s is None else progress_timeout_s
        send = SendCommand(command, target_system, target_component, 0, tuple(params))
        self._pending[key] = _Pending(
            send=send,
            attempts_left=retries,
            timeout_s=timeout_s,
            progress_timeout_s=progress,
            started_s=now_s,
            deadline_s=now_s + timeout_s,
        )
        return send

    def on_ack(
        self, command: int, result: int, source_system: int, source_component: int, now_s: float
    ) -> CommandDone | None:
        """Feed a COMMAND_ACK from ``source_system/source_component``.

        Returns:
            The outcome when the ack finishes a pending command; None for IN_PROGRESS acks and
            for acks that match nothing (late duplicates, acks for someone else's command).
        """
        key = (command, source_system, source_component)
        pending = self._pending.get(key)
        if pending is None:
            return None
        if result == MAV_RESULT_IN_PROGRESS:
            pending.phase = CommandPhase.IN_PROGRESS
            pending.deadline_s = now_s + pending.progress_timeout_s
            return None
        del self._pending[key]
        phase = CommandPhase.ACCEPTED if result == MAV_RESULT_ACCEPTED else CommandPhase.REJECTED
        return CommandDone(command, key, phase, result, pending.attempts, now_s - pending.started_s)

    def poll(self, now_s: float) -> list[SendCommand | CommandDone]:
        """Resends and timeouts due at ``now_s``, in key order (deterministic)."""
        out: list[SendCommand | CommandDone] = []
        for key in sorted(self._pending):
            pending = self._pending[key]
            if now_s < pending.deadline_s:
                continue
            if pending.phase is CommandPhase.WAITING and pending.attempts_left > 0:
                pending.attempts_left -= 1
                pending.attempts += 1
                send = SendCommand(
                    pending.send.command,
                    pending.send.target_system,
                    pending.send.target_component,
                    pending.attempts - 1,
                    pending.send.params,
                )
                pending.deadline_s = now_s + pending.timeout_s
                out.append(send)
                continue
            del self._pending[key]
            out.append(
                CommandDone(
                    key[0],
                    key,
                    CommandPhase.TIMED_OUT,
                    None,
                    pending.attempts,
                    now_s - pending.started_s,
                )
            )
        return out

    def cancel(self, key: CommandKey) -> None:
        """Forget a command (its caller was cancelled); late acks then match nothing."""
        self._pending.pop(key, None)

    def phase(self, key: CommandKey) -> CommandPhase | None:
        """The phase of an in-flight command, None if not in flight."""
        pending = self._pending.get(key)
        return None if pending is None else pending.phase

    def deadline_s(self, key: CommandKey) -> float | None:
        """When ``poll`` next has something to do for this command."""
        pending = self._pending.get(key)
        return None if pending is None else pending.deadline_s

    def next_deadline_s(self) -> float | None:
        """The earliest deadline over all commands in flight."""
        return min((p.deadline_s for p in self._pending.values()), default=None)

    def __len__(self) -> int:
        return len(self._pending)
