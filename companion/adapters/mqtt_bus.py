"""The peer bus: versioned MQTT traffic between companions (DESIGN §7).

``MqttBus`` is the real one, over ``aiomqtt`` (MQTT 3.1.1: amqtt speaks nothing newer). It runs
a reconnect loop with capped exponential back-off, re-subscribes on every connect, keeps a
retained ``online`` status with an ``offline`` will, queues QoS 1 messages while disconnected,
and logs every message in and out as JSONL. ``MemoryBus`` has the same interface over an
in-process ``MemoryHub`` for unit tests of the layers above.

Both share ``PeerBusBase``: publish helpers that stamp the envelope, and the receive path that
drops (and counts) foreign topics, invalid payloads, our own echoes, stale and duplicate
messages before anything reaches ``messages()``.

Typical use::

    async with MqttBus(broker.url, mission.mission.name, sysid=2, log_path=run / "mqtt2.jsonl") as bus:
        await bus.wait_connected(timeout_s=5)
        await bus.publish_obstacles(cells)
        async for inbound in bus.messages():
            ...
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
import urllib.parse
from collections import Counter, deque
from collections.abc import AsyncIterator, Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Protocol, Self

import aiomqtt

from companion.adapters.channel import Channel
from companion.adapters.log_file import AppendOnlyFile
from companion.adapters.tasks import cancel_and_wait
from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.errors import BusError, ConfigError, ProtocolError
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
    payload_for_log,
)
from companion.protocol.topics import SPECS, TopicKind, Topics
from companion.protocol.vehicle_state import VelocityNED

log = logging.getLogger(__name__)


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


class PeerBus(Protocol):
    """What the rest of the companion needs from a bus (both buses satisfy it)."""

    sysid: int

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

    async def publish_assignment(
        self, *, term: int, main_sysid: int, targets: Mapping[int, Cell]
    ) -> VtAssignmentMsg:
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


class PeerBusBase:
    """Stamping, publishing helpers, filtering and logging shared by both buses.

    Args:
        mission: the mission name (topic prefix ``uavtrack/<mission>/``).
        sysid: our sysid (1..254).
        epoch: our boot id (default: boot time in ms from ``clock``).
        clock: wall-clock source for ``t`` and for staleness (inject for tests).
        stale_after_s: per-kind staleness bounds (default ``peer_wire.DEFAULT_STALE_AFTER_S``).
        log_path: JSONL traffic log; None = no log.
        queue_size: bound of the inbound queue (oldest dropped when full, counted).

    Attributes:
        drops: inbound drops by reason (``foreign_topic``, ``invalid``, ``own``, ``stale``,
            ``duplicate``, ``old_epoch``, ``topic_mismatch``, ``queue_overflow``).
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
        stale_after_s: Mapping[TopicKind, float | None] | None = None,
        log_path: str | Path | None = None,
        queue_size: int = 4096,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ConfigError("bus", "sysid", f"must be 1..254, got {sysid}")
        self.topics = Topics(mission)
        self.sysid = sysid
        self._clock = clock
        self.epoch = _default_epoch(clock) if epoch is None else epoch
        self._stamper = Stamper(sysid, self.epoch)
        self._filter = (
            PeerFilter(sysid) if stale_after_s is None else PeerFilter(sysid, dict(stale_after_s))
        )
        self.drops: Counter[str] = self._filter.drops
        self.send_drops: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self._inbound: Channel[InboundMessage] = Channel(queue_size)
        self._log = AppendOnlyFile(log_path) if log_path is not None else None
        self._log_open = False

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

    async def publish_assignment(
        self, *, term: int, main_sysid: int, targets: Mapping[int, Cell]
    ) -> VtAssignmentMsg:
        """Publish ``vt/assignment`` (QoS 1): the virtual target of each tracker for a term."""
        msg = VtAssignmentMsg(
            **self._stamp(), term=term, main_sysid=main_sysid, targets=dict(targets)
        )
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
            Whether it was handed to the broker now (QoS 1 messages that were not are queued
            and sent after the next connect).
        """
        kind = kind_of(message)
        topic = self.topics.for_kind(kind, message.sysid)
        spec = SPECS[kind]
        payload = encode(message)
        self._log_line("out", topic, payload, spec.qos, spec.retain, None)
        self.sent[kind.value] += 1
        return await self._transmit(topic, payload, spec.qos, spec.retain)

    async def _transmit(self, topic: str, payload: bytes, qos: int, retain: bool) -> bool:
        raise NotImplementedError

    # -- receiving ---------------------------------------------------------------------------

    def _receive(self, topic: str, payload: bytes, retain: bool = False) -> InboundMessage | None:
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

    def messages(self) -> AsyncIterator[InboundMessage]:
        """Inbound messages that passed every filter, in arrival order (one consumer).

        The iterator ends once the bus is closed and the queued messages are drained.
        """
        return self._inbound

    def _log_line(
        self,
        direction: str,
        topic: str,
        payload: bytes,
        qos: int | None,
        retain: bool,
        drop: str | None,
    ) -> None:
        if self._log is None or not self._log_open:
            return
        record = {
            "wall_t": time.time(),
            "dir": direction,
            "topic": topic,
            "qos": qos,
            "retain": retain,
            "drop": drop,
            "payload": payload_for_log(payload),
        }
        try:
            line = json.dumps(record, separators=(",", ":"))
        except RecursionError:  # nested just deep enough to pass alone, not inside the record
            record["payload"] = payload.decode("utf-8", "replace")
            line = json.dumps(record, separators=(",", ":"))
        self._log.write((line + "\n").encode("utf-8"))

    async def _begin(self) -> None:
        self._inbound.reopen()
        if self._log is not None:
            await self._log.__aenter__()
            self._log_open = True

    async def _end(self) -> None:
        self._inbound.close()
        if self._log is not None and self._log_open:
            self._log_open = False
            await self._log.__aexit__(None, None, None)


@dataclass(frozen=True, slots=True)
class BrokerAddress:
    """A parsed ``mqtt://[user:pass@]host:port`` URL."""

    host: str
    port: int
    username: str | None = None
    password: str | None = None


def parse_broker_url(url: str) -> BrokerAddress:
    """Parse an ``mqtt://`` broker URL (port defaults to 1883).

    Raises:
        ConfigError: not an ``mqtt://`` URL (source ``broker``, key ``url``).
    """
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "mqtt" or not parts.hostname:
        raise ConfigError("broker", "url", f"{url!r}: expected mqtt://HOST[:PORT]")
    try:
        port = parts.port or 1883
    except ValueError as exc:
        raise ConfigError("broker", "url", f"{url!r}: {exc}") from exc
    return BrokerAddress(parts.hostname, port, parts.username, parts.password)


class MqttBus(PeerBusBase):
    """The real peer bus over aiomqtt; an async context manager owning its reconnect loop.

    Args:
        url: ``mqtt://[user:pass@]host:port``.
        mission: mission name.
        sysid: our sysid.
        username: broker user (overrides the URL's).
        password: broker password (overrides the URL's).
        keepalive_s: MQTT keepalive; the broker publishes the will after ~1.5x this of silence.
        backoff_initial_s: first reconnect delay.
        backoff_max_s: reconnect delay cap (doubling in between).
        publish_timeout_s: how long one publish may wait for the client.
        outbox_size: QoS 1 messages kept while disconnected (oldest dropped beyond).
        **kwargs: see ``PeerBusBase``.

    Attributes:
        connects: successful connections so far (a reconnect makes it > 1).
    """

    def __init__(
        self,
        url: str,
        mission: str,
        sysid: int,
        *,
        username: str | None = None,
        password: str | None = None,
        keepalive_s: int = 5,
        backoff_initial_s: float = 0.1,
        backoff_max_s: float = 5.0,
        publish_timeout_s: float = 5.0,
        outbox_size: int = 1000,
        **kwargs: Any,
    ) -> None:
        super().__init__(mission, sysid, **kwargs)
        self.address = parse_broker_url(url)
        self.url = url
        self._username = username if username is not None else self.address.username
        self._password = password if password is not None else self.address.password
        if not 0 < backoff_initial_s <= backoff_max_s:
            raise ConfigError("bus", "backoff", "need 0 < backoff_initial_s <= backoff_max_s")
        self.keepalive_s = keepalive_s
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.publish_timeout_s = publish_timeout_s
        self.connects = 0
        self._client: aiomqtt.Client | None = None
        self._connected = asyncio.Event()
        self._outbox: deque[tuple[str, bytes, int, bool]] = deque(maxlen=outbox_size)
        self._task: asyncio.Task[None] | None = None
        self.last_error: str | None = None
        #: why the broker refused our very first session (credentials, ACL); no retry then
        self.refused: str | None = None
        self._settled = asyncio.Event()  # set on every connect and on a refusal

    @property
    def queued(self) -> int:
        """QoS 1 messages waiting for the next broker session."""
        return len(self._outbox)

    @property
    def connected(self) -> bool:
        """Whether a broker session is up right now."""
        return self._connected.is_set()

    async def wait_connected(self, timeout_s: float = 5.0) -> None:
        """Wait for a broker session.

        Raises:
            BusError: none within ``timeout_s`` (carries the last connection error).
        """
        try:
            async with asyncio.timeout(timeout_s):
                while not self._connected.is_set():
                    if self.refused is not None:
                        raise BusError(
                            f"{self.url} refused the session: {self.refused} "
                            "(check --username / --password and the broker's ACL)"
                        )
                    self._settled.clear()
                    await self._settled.wait()
        except TimeoutError:
            raise BusError(
                f"no MQTT session with {self.url} within {timeout_s} s: {self.last_error}"
            ) from None

    async def __aenter__(self) -> Self:
        if self._task is not None:
            raise RuntimeError("MqttBus is not re-entrant")
        await self._begin()
        self._task = asyncio.create_task(self._run(), name=f"mqtt bus {self.sysid}")
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            client = self._client
            if client is not None and self.connected:
                # say goodbye ourselves: a clean DISCONNECT suppresses the will
                # a cancelled owner (TaskGroup teardown, Ctrl-C) is an orderly shutdown too
                orderly = exc is None or isinstance(exc, asyncio.CancelledError)
                reason = "shutdown" if orderly else f"error: {type(exc).__name__}"
                msg = UavStatusMsg(**self._stamp(), status="offline", reason=reason[:64])
                payload = encode(msg)
                topic = self.topics.status(self.sysid)
                self._log_line("out", topic, payload, 1, True, None)
                try:
                    async with asyncio.timeout(2.0):
                        await client.publish(topic, payload, qos=1, retain=True)
                except (aiomqtt.MqttError, TimeoutError) as err:
                    log.warning("bus %d: could not publish offline status: %s", self.sysid, err)
        finally:
            task, self._task = self._task, None
            if task is not None:
                await cancel_and_wait(task)
            await self._end()

    def _make_client(self) -> aiomqtt.Client:
        # the will is rebuilt per connect: its seq is reserved right after this session's
        # "online", so receivers see it as the newer status of the two
        online = UavStatusMsg(**self._stamp(), status="online")
        will = UavStatusMsg(**self._stamp(), status="offline", reason="lost")
        self._online_payload = encode(online)
        return aiomqtt.Client(
            self.address.host,
            self.address.port,
            username=self._username,
            password=self._password,
            identifier=f"uavtrack-{self.topics.mission}-{self.sysid}-{self.epoch}",
            protocol=aiomqtt.ProtocolVersion.V311,
            will=aiomqtt.Will(self.topics.status(self.sysid), encode(will), qos=1, retain=True),
            clean_session=True,
            keepalive=self.keepalive_s,
            timeout=self.publish_timeout_s,
        )

    async def _run(self) -> None:
        backoff_s = self.backoff_initial_s
        while True:
            client = self._make_client()
            try:
                async with client:
                    for topic_filter in self.topics.subscriptions():
                        await client.subscribe(topic_filter, qos=1)
                    topic = self.topics.status(self.sysid)
                    self._log_line("out", topic, self._online_payload, 1, True, None)
                    await client.publish(topic, self._online_payload, qos=1, retain=True)
                    self._client = client
                    self.connects += 1
                    self._connected.set()
                    self._settled.set()
                    backoff_s = self.backoff_initial_s
                    log.info("bus %d: connected to %s", self.sysid, self.url)
                    await self._flush_outbox(client)
                    async for message in client.messages:
                        try:
                            self._receive(
                                str(message.topic), _as_bytes(message.payload), message.retain
                            )
                        except Exception:  # one bad delivery must not take the bus down
                            log.exception("bus %d: failed to handle a message", self.sysid)
                            self._filter.count("handler_error")
            except aiomqtt.MqttError as exc:
                self.last_error = str(exc)
                log.info("bus %d: broker %s: %s", self.sysid, self.url, exc)
                if self.connects == 0 and _refused_for_good(exc):
                    # Wrong credentials do not get better by retrying: say so at once.
                    self.refused = str(exc)
                    self._settled.set()
                    return
            finally:
                self._client = None
                self._connected.clear()
            await asyncio.sleep(backoff_s)
            backoff_s = min(backoff_s * 2, self.backoff_max_s)

    async def _flush_outbox(self, client: aiomqtt.Client) -> None:
        while self._outbox:
            topic, payload, qos, retain = self._outbox[0]
            await client.publish(topic, payload, qos=qos, retain=retain)
            self._outbox.popleft()

    async def _transmit(self, topic: str, payload: bytes, qos: int, retain: bool) -> bool:
        client = self._client
        if client is not None and self.connected:
            try:
                await client.publish(topic, payload, qos=qos, retain=retain)
                return True
            except aiomqtt.MqttError as exc:
                self.last_error = str(exc)
        if qos == 0:
            self.send_drops["not_connected"] += 1  # QoS 0 is live data: late is useless
            return False
        if len(self._outbox) == self._outbox.maxlen:
            self.send_drops["outbox_overflow"] += 1
        self._outbox.append((topic, payload, qos, retain))
        return False


def _as_bytes(payload: object) -> bytes:
    if isinstance(payload, bytes | bytearray):
        return bytes(payload)
    return b"" if payload is None else str(payload).encode("utf-8")


class MemoryHub:
    """An in-process stand-in for a broker: delivery to every bus, retained messages, wills."""

    def __init__(self) -> None:
        self._buses: list[MemoryBus] = []
        self.retained: dict[str, bytes] = {}

    def _attach(self, bus: MemoryBus) -> None:
        self._buses.append(bus)
        # like amqtt, hand every retained message over; the bus filters by topic
        for topic, payload in sorted(self.retained.items()):
            bus._receive(topic, payload, retain=True)

    def _detach(self, bus: MemoryBus) -> None:
        if bus in self._buses:
            self._buses.remove(bus)

    def deliver(self, topic: str, payload: bytes, retain: bool) -> None:
        """Publish to every attached bus (the sender too, as a broker echoes subscriptions)."""
        if retain:
            self.retained[topic] = payload
        for bus in list(self._buses):
            bus._receive(topic, payload)


class MemoryBus(PeerBusBase):
    """A ``PeerBus`` over a ``MemoryHub``: same schemas, filters and log, no network.

    Args:
        hub: the shared hub.
        mission: mission name.
        sysid: our sysid.
        **kwargs: see ``PeerBusBase``.
    """

    def __init__(self, hub: MemoryHub, mission: str, sysid: int, **kwargs: Any) -> None:
        super().__init__(mission, sysid, **kwargs)
        self.hub = hub
        self._will: bytes | None = None
        self._open = False

    async def __aenter__(self) -> Self:
        if self._open:
            raise RuntimeError("MemoryBus is not re-entrant")
        await self._begin()
        self._open = True
        self.hub._attach(self)
        await self.publish_status("online")
        will = UavStatusMsg(**self._stamp(), status="offline", reason="lost")
        self._will = encode(will)
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._open:
            await self.publish_status("offline", "shutdown")
        self._close()
        await self._end()

    def kill(self) -> None:
        """Vanish abruptly: the hub publishes our will, as a broker would."""
        if self._open and self._will is not None:
            self._close()
            self.hub.deliver(self.topics.status(self.sysid), self._will, retain=True)

    def _close(self) -> None:
        self._open = False
        self.hub._detach(self)

    async def _transmit(self, topic: str, payload: bytes, qos: int, retain: bool) -> bool:
        if not self._open:
            self.send_drops["not_connected"] += 1
            return False
        self.hub.deliver(topic, payload, retain)
        return True


#: CONNACK refusals no retry can fix: MQTT 3.1.1's "bad user name or password" (4) and "not
#: authorised" (5), and the MQTT 5 reason codes paho maps them to (0x86, 0x87).
_REFUSED_FOR_GOOD = frozenset({4, 5, 0x86, 0x87})


def _refused_for_good(exc: aiomqtt.MqttError) -> bool:
    # aiomqtt raises its MqttConnectError (a MqttCodeError) for a refused CONNACK
    if not isinstance(exc, aiomqtt.MqttCodeError):
        return False
    rc = getattr(exc, "rc", None)
    return getattr(rc, "value", rc) in _REFUSED_FOR_GOOD
