"""A tiny pymavlink-encoded autopilot playing the vehicle side in link tests.

It speaks as sysid S / compid 1 over any ``Transport``: UDP to the companion's ``udpin`` port
(``companion_port``), or the far end of ``memory_pair()`` (``transport``). It answers commands
per a policy table and records everything the companion sends (with the arrival time).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.transports import Receiver, Transport, UdpTransport


@dataclass
class CommandPolicy:
    """How the fake answers one command id.

    Attributes:
        result: the MAV_RESULT to ack with.
        ignore_first: drop this many attempts before answering (to exercise retries).
        silent: never answer.
        in_progress_first: send one IN_PROGRESS ack before the final one.
    """

    result: int = mavlink.MAV_RESULT_ACCEPTED
    ignore_first: int = 0
    silent: bool = False
    in_progress_first: bool = False


@dataclass
class Received:
    msg: Any
    time_s: float


@dataclass
class FakeAutopilot:
    sysid: int
    companion_port: int | None = None
    transport: Transport | None = None
    autopilot: int = mavlink.MAV_AUTOPILOT_PX4
    heartbeat_period_s: float = 0.2
    custom_mode: int = 0
    policies: dict[int, CommandPolicy] = field(default_factory=dict)
    received: list[Received] = field(default_factory=list)
    heartbeats_enabled: bool = True
    on_command: Callable[[Any], None] | None = None
    lost: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.transport is None:
            if self.companion_port is None:
                raise ValueError("give companion_port (UDP) or transport")
            self.transport = UdpTransport("127.0.0.1", self.companion_port, listen=False)
        self.mav = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self._task: asyncio.Task[None] | None = None
        self.attempts: dict[int, int] = {}

    # receiving ---------------------------------------------------------------------------
    def _on_bytes(self, data: bytes, source: tuple[str, int] | None = None) -> bool:
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            self.received.append(Received(msg, time.monotonic()))
            if msg.get_type() == "COMMAND_LONG":
                self._answer(msg)
        return True

    # sending -----------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        self.send_raw(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        assert self.transport is not None
        self.transport.send(data)

    def heartbeat(self) -> Any:
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR,
            self.autopilot,
            1,
            self.custom_mode,
            mavlink.MAV_STATE_STANDBY,
        )

    def _answer(self, cmd: Any) -> None:
        if self.on_command is not None:
            self.on_command(cmd)
        policy = self.policies.get(cmd.command, CommandPolicy())
        n = self.attempts.get(cmd.command, 0)
        self.attempts[cmd.command] = n + 1
        if policy.silent or n < policy.ignore_first:
            return
        if policy.in_progress_first:
            self.send(
                self.mav.command_ack_encode(
                    cmd.command, mavlink.MAV_RESULT_IN_PROGRESS, 50, 0, self.sysid, 191
                )
            )
        self.send(self.mav.command_ack_encode(cmd.command, policy.result, 100, 0, self.sysid, 191))

    async def _heartbeats(self) -> None:
        while True:
            if self.heartbeats_enabled:
                self.send(self.heartbeat())
            await asyncio.sleep(self.heartbeat_period_s)

    async def __aenter__(self) -> FakeAutopilot:
        assert self.transport is not None
        await self.transport.open(Receiver(self._on_bytes, self.lost.append, lambda _r: None))
        self._task = asyncio.create_task(self._heartbeats(), name="fake autopilot heartbeat")
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.wait({self._task})
        if self.transport is not None:
            await self.transport.aclose()

    # queries -----------------------------------------------------------------------------
    def of_type(self, kind: str) -> list[Received]:
        return [r for r in self.received if r.msg.get_type() == kind]
