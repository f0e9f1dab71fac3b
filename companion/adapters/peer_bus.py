"""What every peer bus does, whatever carries its bytes: stamp, sign, publish, receive, judge.

``PeerBusBase`` builds the versioned payloads of ``companion.protocol.peer_wire`` (stamping the
envelope: sysid, boot epoch, sequence number, wall time), signs them with this tracker's Ed25519
key (``companion.protocol.peer_auth``), publishes each in our own ``uav/<sysid>/`` subtree through
the transport of a subclass (``MqttBus`` over aiomqtt, ``MemoryBus`` in-process), and runs every
delivery through one receive path, cheapest check first:

1. the topic: not this mission's peer topics (``foreign_topic``), our own echo (``own``), an
   author outside the fleet roster (``unknown_sender``, never tracked);
2. the signature, against the author's roster key (``missing_signature``, ``bad_signature``),
   at most ``max_verify_rate_hz`` checks per member per second (``verify_rate_limited``);
3. the schema (``invalid``);
4. ``PeerFilter``: authorship (``topic_mismatch``, ``topic_sysid_mismatch``,
   ``author_mismatch``), replays (``old_epoch``, ``duplicate``) and stamps or epochs no clock
   skew explains (``implausible_stamp``, ``implausible_epoch``);
5. a bounded queue per kind (``queue_overflow_<kind>``, oldest of that kind dropped), so a flood
   of one kind costs the others nothing (``companion/adapters/kind_queues.py``).

Every drop is counted in ``drops`` by reason. What is kept reaches ``messages()`` with its transit
age measured without trusting the sender's clock. Whether that age makes the data too old to use
is not the bus's call: the core's ``PeerTable`` applies the one staleness rule
(``companion/core/peers.py``).

A bus is authenticated or, explicitly, not: given ``private_key`` it signs everything it
publishes, given ``roster`` it verifies everything it receives; ``insecure=True`` turns both off
and is the only way to have neither.
"""

from __future__ import annotations

import abc
import math
import time
from collections import Counter
from collections.abc import AsyncIterator, Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.bus_api import InboundMessage
from companion.adapters.fleet_keys import check_bus_auth
from companion.adapters.kind_queues import KindQueues, SenderRate
from companion.adapters.traffic_log import DEFAULT_MAX_BYTES, TrafficLog
from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment
from companion.errors import ConfigError, ProtocolError
from companion.protocol.peer_auth import Roster, sign, verify
from companion.protocol.peer_filter import PeerFilter
from companion.protocol.peer_wire import (
    MAX_OBSTACLE_CELLS,
    EventKind,
    EventMsg,
    JsonScalar,
    NedModel,
    ObstaclesMsg,
    PeerMessage,
    Stamper,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VelocityModel,
    VtAssignmentMsg,
    decode,
    encode,
    kind_of,
)
from companion.protocol.topics import SPECS, TopicKind, Topics
from companion.protocol.vehicle_state import VelocityNED

#: Signature checks per second per fleet member: a tracker sends ~10-20 messages a second.
DEFAULT_VERIFY_RATE_HZ = 200.0
#: Inbound queue bound per kind: states and statuses come from every peer every tick; the rest
#: are rare, so a flood of them is cut short.
DEFAULT_QUEUE_SIZES: dict[TopicKind, int] = {
    TopicKind.STATE: 256,
    TopicKind.STATUS: 256,
    TopicKind.TARGET: 64,
    TopicKind.VT_ASSIGNMENT: 64,
    TopicKind.OBSTACLES: 64,
    TopicKind.EVENT: 64,
}


def _default_epoch(clock: Callable[[], float]) -> int:
    # boot time in ms: a restarted companion gets a larger epoch, so old-boot traffic loses
    return int(clock() * 1000)


class PeerBusBase(abc.ABC):
    """Stamping, publishing helpers, filtering and logging shared by every bus.

    Args:
        mission: the mission name (topic prefix ``uavtrack/<mission>/``).
        sysid: our sysid (1..254).
        epoch: our boot id (default: boot time in ms from ``clock``).
        private_key: this tracker's signing key; everything published is signed with it.
        roster: the fleet's public keys; everything received must be signed by its author's.
        insecure: neither sign nor verify (explicit: without it, a key or a roster is needed).
        clock: wall-clock source for ``t``, the epoch and ``received_t`` (inject for tests).
        steady_clock: a clock never stepped (monotonic), for transit ages and the check budget:
            our own wall clock stepped back must not make every peer's stamps look ahead.
        log_path: JSONL traffic log; None = no log.
        log_max_bytes: the traffic log's byte budget for this run (see ``TrafficLog``).
        queue_sizes: inbound queue bounds per kind, over ``DEFAULT_QUEUE_SIZES``.
        max_verify_rate_hz: signature checks per second per fleet member; deliveries beyond
            are dropped unchecked (``verify_rate_limited``), so forgeries cannot eat the CPU.

    Attributes:
        drops: inbound drops by reason (see the module docstring; also ``handler_error``).
        send_drops: outbound messages not delivered to the broker, by reason.
        sent: messages handed to the transport, by kind.

    Raises:
        ConfigError: a bad sysid; neither key nor roster without ``insecure``, or either with
            it; a key that is not this sysid's in the roster.
    """

    def __init__(
        self,
        mission: str,
        sysid: int,
        *,
        private_key: Ed25519PrivateKey | None = None,
        roster: Roster | None = None,
        insecure: bool = False,
        epoch: int | None = None,
        clock: Callable[[], float] = time.time,
        steady_clock: Callable[[], float] = time.monotonic,
        log_path: str | Path | None = None,
        log_max_bytes: int = DEFAULT_MAX_BYTES,
        queue_sizes: Mapping[TopicKind, int] | None = None,
        max_verify_rate_hz: float = DEFAULT_VERIFY_RATE_HZ,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ConfigError("bus", "sysid", f"must be 1..254, got {sysid}")
        check_bus_auth(sysid, private_key, roster, insecure)
        self.topics = Topics(mission)
        self._sysid = sysid
        self._clock = clock
        self._steady_clock = steady_clock
        self._private_key = private_key
        self._roster = roster
        self.epoch = _default_epoch(clock) if epoch is None else epoch
        self._stamper = Stamper(sysid, self.epoch)
        fleet = frozenset(roster) if roster is not None else None
        self._filter = PeerFilter(sysid, fleet=fleet, authenticated=roster is not None)
        self.drops: Counter[str] = self._filter.drops
        self.send_drops: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self._inbound: KindQueues[TopicKind, InboundMessage] = KindQueues(
            {**DEFAULT_QUEUE_SIZES, **(queue_sizes or {})}
        )
        self._log = TrafficLog(log_path, max_bytes=log_max_bytes) if log_path else None
        self._verify_budget = SenderRate(max_verify_rate_hz)

    @property
    def sysid(self) -> int:
        """Our sysid."""
        return self._sysid

    @property
    def signing(self) -> bool:
        """Whether what we publish is signed."""
        return self._private_key is not None

    @property
    def verifying(self) -> bool:
        """Whether what we receive must be signed by a fleet member."""
        return self._roster is not None

    @property
    def log_dropped_lines(self) -> int:
        """Traffic log lines not written because its byte budget was spent."""
        return self._log.dropped_lines if self._log is not None else 0

    def queued_by_kind(self) -> dict[TopicKind, int]:
        """Inbound messages waiting for ``messages()``, by kind (each at most its bound)."""
        return self._inbound.sizes()

    @property
    def tracked_senders(self) -> int:
        """Senders the replay filter keeps state for (at most the fleet's size)."""
        return len(self._filter.senders)

    # -- building and publishing -------------------------------------------------------------

    def _stamp(self) -> dict[str, Any]:
        return self._stamper.envelope(self._clock())

    async def publish_state(
        self,
        *,
        position_ned: LocalNED,
        position_cells: tuple[float, float],
        velocity_ned: VelocityNED,
        role: str,
        planner: str,
        status: str,
        step: int | None = None,
        goal: tuple[int, int] | None = None,
        chase_s: float | None = None,
    ) -> UavStateMsg:
        """Publish ``uav/<us>/state`` (QoS 0).

        Raises:
            ValueError: a non-finite number or an out-of-range field (pydantic's message).
        """
        x, y = position_cells
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"position_cells must be finite, got {position_cells}")
        msg = UavStateMsg(
            **self._stamp(),
            position_ned=NedModel.of(position_ned),
            position_cells=(x, y),
            cell=(math.floor(x), math.floor(y)),
            velocity_ned=VelocityModel.of(velocity_ned),
            role=role,
            planner=planner,
            status=status,
            step=step,
            chase_s=chase_s,
            goal=goal,
        )
        await self.publish(msg)
        return msg

    async def publish_status(
        self, status: Literal["online", "offline"], reason: str = ""
    ) -> UavStatusMsg:
        """Publish ``uav/<us>/status`` (QoS 1, retained): ``online`` or ``offline``."""
        msg = UavStatusMsg(**self._stamp(), status=status, reason=reason)
        await self.publish(msg)
        return msg

    async def publish_target(
        self,
        *,
        cell: Cell,
        position_ned: LocalNED,
        velocity_ned: VelocityNED | None,
        source_sysid: int,
        age_s: float,
    ) -> TargetMsg:
        """Publish ``uav/<us>/target`` (QoS 0): a sighting, ``age_s`` old when sent."""
        msg = TargetMsg(
            **self._stamp(),
            cell=cell,
            position_ned=NedModel.of(position_ned),
            velocity_ned=None if velocity_ned is None else VelocityModel.of(velocity_ned),
            source_sysid=source_sysid,
            age_s=age_s,
        )
        await self.publish(msg)
        return msg

    async def publish_assignment(self, assignment: VtAssignment) -> VtAssignmentMsg:
        """Publish ``uav/<us>/vt`` (QoS 1): the virtual target of each tracker for a term."""
        msg = VtAssignmentMsg.of(assignment, self._stamp())
        await self.publish(msg)
        return msg

    async def publish_obstacles(self, cells: Iterable[Cell]) -> list[ObstaclesMsg]:
        """Publish ``uav/<us>/obstacles`` (QoS 1), split into messages of at most 4096 cells."""
        ordered = sorted(set(cells))
        out: list[ObstaclesMsg] = []
        for start in range(0, len(ordered), MAX_OBSTACLE_CELLS):
            msg = ObstaclesMsg(**self._stamp(), cells=ordered[start : start + MAX_OBSTACLE_CELLS])
            await self.publish(msg)
            out.append(msg)
        return out

    async def publish_event(
        self, event: EventKind, details: Mapping[str, JsonScalar] | None = None
    ) -> EventMsg:
        """Publish ``uav/<us>/events`` (QoS 1): caught / escaped / collision / failsafe / aborted."""
        msg = EventMsg(**self._stamp(), event=event, details=dict(details or {}))
        await self.publish(msg)
        return msg

    async def publish(self, message: PeerMessage) -> bool:
        """Publish an already-built payload on its topic with its QoS/retain.

        Returns:
            Whether it was handed to the transport now (QoS 1 messages that were not may be
            queued by the transport and sent after the next connect).
        """
        kind = kind_of(message)
        topic = self.topics.for_kind(kind, message.sysid)
        spec = SPECS[kind]
        payload = self._wire(topic, message)
        self._log_line("out", topic, payload, spec.qos, spec.retain, None)
        self.sent[kind.value] += 1
        return await self._transmit(topic, payload, spec.qos, spec.retain)

    def _wire(self, topic: str, message: PeerMessage) -> bytes:
        """The bytes of ``message`` on ``topic``: encoded, and signed when we have a key."""
        payload = encode(message)
        if self._private_key is not None:
            payload = sign(self._private_key, topic, payload)
        return payload

    @abc.abstractmethod
    async def _transmit(self, topic: str, payload: bytes, qos: int, retain: bool) -> bool:
        """Hand one payload to the transport; whether it went out now."""

    # -- receiving ---------------------------------------------------------------------------

    def receive(self, topic: str, payload: bytes, retain: bool = False) -> InboundMessage | None:
        """Judge one delivery from the transport; queue it for ``messages()`` if it is kept.

        Returns:
            The kept message, None if it was dropped (and counted in ``drops``).
        """
        now = self._clock()
        steady = self._steady_clock()
        ref = self.topics.parse(topic)
        if ref is None:
            # amqtt hands new clients retained messages of topics they never subscribed to
            return self._drop("foreign_topic", topic, payload, retain)
        if ref.sysid == self._sysid:
            return self._drop("own", topic, payload, retain)
        body = payload
        if self._roster is not None:
            budget = self._verify_budget
            verdict = verify(self._roster, topic, payload, lambda s: budget.allow(s, steady))
            if verdict.failure is not None:
                return self._drop(verdict.failure, topic, payload, retain)
            body = verdict.body
        try:
            message = decode(body)
        except ProtocolError:
            return self._drop("invalid", topic, payload, retain)
        reason = self._filter.check(ref, message, steady, retained=retain, wall_s=now)
        if reason is not None:
            return self._drop(reason, topic, payload, retain)
        self._log_line("in", topic, payload, None, retain, None)
        inbound = InboundMessage(ref.kind, topic, message, now, self._filter.last_age_s)
        if not self._inbound.send(ref.kind, inbound):
            self._filter.count(f"queue_overflow_{ref.kind.value}")
        return inbound

    def _drop(self, reason: str, topic: str, payload: bytes, retain: bool) -> InboundMessage | None:
        """Count and log a dropped delivery; None, for ``receive`` to return."""
        self._filter.count(reason)
        self._log_line("in", topic, payload, None, retain, reason)
        return None

    def count_drop(self, reason: str) -> None:
        """Count an inbound drop the transport decided (a delivery its handler failed on)."""
        self._filter.count(reason)

    def messages(self) -> AsyncIterator[InboundMessage]:
        """Inbound messages that passed every filter, in arrival order (one consumer).

        The iterator ends once the bus is closed and the queued messages are drained.
        """
        return self._inbound

    def _log_line(
        self,
        direction: Literal["in", "out"],
        topic: str,
        payload: bytes,
        qos: int | None,
        retain: bool,
        drop: str | None,
    ) -> None:
        if self._log is not None:
            self._log.record(direction, topic, payload, qos, retain, drop)

    async def _begin(self) -> None:
        self._inbound.reopen()
        if self._log is not None:
            await self._log.__aenter__()

    async def _end(self) -> None:
        self._inbound.close()
        if self._log is not None:
            await self._log.__aexit__(None, None, None)
