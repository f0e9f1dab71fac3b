"""What every peer bus does, whatever carries its bytes: stamp, publish, receive and judge.

``PeerBusBase`` builds the versioned payloads of ``companion.protocol.peer_wire`` (stamping the
envelope: sysid, boot epoch, sequence number, wall time), hands them to the transport of a
subclass (``MqttBus`` over aiomqtt, ``MemoryBus`` in-process), and runs every delivery through one
receive path: foreign topics, invalid payloads, our own echoes and duplicates are dropped and
counted; what is kept reaches ``messages()`` with its transit age measured without trusting the
sender's clock. Whether that age makes the data too old to use is not the bus's call: the core's
``PeerTable`` applies the one staleness rule (``companion/core/peers.py``).
"""

from __future__ import annotations

import abc
import math
import time
from collections import Counter
from collections.abc import AsyncIterator, Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

from companion.adapters.channel import Channel
from companion.adapters.traffic_log import TrafficLog
from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment
from companion.errors import ConfigError, ProtocolError
from companion.protocol.peer_wire import (
    MAX_OBSTACLE_CELLS,
    EventKind,
    EventMsg,
    JsonScalar,
    NedModel,
    ObstaclesMsg,
    PeerFilter,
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


@dataclass(frozen=True, slots=True)
class InboundMessage:
    """A validated peer message that passed every filter.

    Attributes:
        kind: the topic kind.
        topic: the topic it arrived on.
        message: the payload model (``message.sysid`` is the sender).
        received_t: receive time on the bus clock (wall seconds).
        age_s: how old it was on arrival, measured without trusting the sender's clock
            (``PeerFilter.age_s``): a peer's data is ``age_s`` older than our receive time.
    """

    kind: TopicKind
    topic: str
    message: PeerMessage
    received_t: float
    age_s: float = 0.0

    @property
    def assignment(self) -> VtAssignment | None:
        """The core assignment a ``vt/assignment`` message carries, None for other kinds."""
        m = self.message
        return m.to_core() if isinstance(m, VtAssignmentMsg) else None

    @property
    def obstacles(self) -> list[Cell] | None:
        """The cells a ``map/obstacles`` message carries, None for other kinds."""
        m = self.message
        return m.to_core() if isinstance(m, ObstaclesMsg) else None


class PeerBus(Protocol):
    """What the rest of the companion needs from a bus (both buses satisfy it)."""

    @property
    def sysid(self) -> int:
        """Our sysid: the sender of everything we publish."""
        ...

    async def publish_state(
        self,
        *,
        position_ned: LocalNED,
        position_cells: tuple[float, float],
        velocity_ned: VelocityNED,
        role: str,
        planner: str,
        status: str,
    ) -> UavStateMsg:
        """Publish our state."""
        ...

    async def publish_target(
        self,
        *,
        cell: Cell,
        position_ned: LocalNED,
        velocity_ned: VelocityNED | None,
        source_sysid: int,
        age_s: float,
    ) -> TargetMsg:
        """Publish a target sighting."""
        ...

    async def publish_assignment(self, assignment: VtAssignment) -> VtAssignmentMsg:
        """Publish a VTB-T assignment."""
        ...

    async def publish_obstacles(self, cells: Iterable[Cell]) -> list[ObstaclesMsg]:
        """Publish discovered obstacle cells."""
        ...

    async def publish_event(
        self, event: EventKind, details: Mapping[str, JsonScalar] | None = None
    ) -> EventMsg:
        """Publish a mission event."""
        ...

    def messages(self) -> AsyncIterator[InboundMessage]:
        """Inbound messages that passed the filters."""
        ...


def _default_epoch(clock: Callable[[], float]) -> int:
    # boot time in ms: a restarted companion gets a larger epoch, so old-boot traffic loses
    return int(clock() * 1000)


class PeerBusBase(abc.ABC):
    """Stamping, publishing helpers, filtering and logging shared by every bus.

    Args:
        mission: the mission name (topic prefix ``uavtrack/<mission>/``).
        sysid: our sysid (1..254).
        epoch: our boot id (default: boot time in ms from ``clock``).
        clock: wall-clock source for ``t`` and for transit ages (inject for tests).
        log_path: JSONL traffic log; None = no log.
        queue_size: bound of the inbound queue (oldest dropped when full, counted).

    Attributes:
        drops: inbound drops by reason (``foreign_topic``, ``invalid``, ``own``, ``duplicate``,
            ``old_epoch``, ``topic_mismatch``, ``queue_overflow``, ``handler_error``).
        send_drops: outbound messages not delivered to the broker, by reason.
        sent: messages handed to the transport, by kind.
    """

    def __init__(
        self,
        mission: str,
        sysid: int,
        *,
        epoch: int | None = None,
        clock: Callable[[], float] = time.time,
        log_path: str | Path | None = None,
        queue_size: int = 4096,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ConfigError("bus", "sysid", f"must be 1..254, got {sysid}")
        self.topics = Topics(mission)
        self._sysid = sysid
        self._clock = clock
        self.epoch = _default_epoch(clock) if epoch is None else epoch
        self._stamper = Stamper(sysid, self.epoch)
        self._filter = PeerFilter(sysid)
        self.drops: Counter[str] = self._filter.drops
        self.send_drops: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self._inbound: Channel[InboundMessage] = Channel(queue_size)
        self._log = TrafficLog(log_path) if log_path is not None else None

    @property
    def sysid(self) -> int:
        """Our sysid."""
        return self._sysid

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
        """Publish ``target`` (QoS 0): a sighting, ``age_s`` old when sent."""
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
        """Publish ``vt/assignment`` (QoS 1): the virtual target of each tracker for a term."""
        msg = VtAssignmentMsg.of(assignment, self._stamp())
        await self.publish(msg)
        return msg

    async def publish_obstacles(self, cells: Iterable[Cell]) -> list[ObstaclesMsg]:
        """Publish ``map/obstacles`` (QoS 1), split into messages of at most 4096 cells."""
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
        """Publish ``events`` (QoS 1): caught / escaped / collision / failsafe / aborted."""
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
        payload = encode(message)
        self._log_line("out", topic, payload, spec.qos, spec.retain, None)
        self.sent[kind.value] += 1
        return await self._transmit(topic, payload, spec.qos, spec.retain)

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
        ref = self.topics.parse(topic)
        if ref is None:
            # amqtt hands new clients retained messages of topics they never subscribed to
            self._filter.count("foreign_topic")
            self._log_line("in", topic, payload, None, retain, "foreign_topic")
            return None
        try:
            message = decode(payload)
        except ProtocolError:
            self._filter.count("invalid")
            self._log_line("in", topic, payload, None, retain, "invalid")
            return None
        reason = self._filter.check(ref, message, now)
        if reason is not None:
            self._filter.count(reason)
            self._log_line("in", topic, payload, None, retain, reason)
            return None
        self._log_line("in", topic, payload, None, retain, None)
        inbound = InboundMessage(ref.kind, topic, message, now, self._filter.last_age_s)
        if not self._inbound.send(inbound):
            self._filter.count("queue_overflow")
        return inbound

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
