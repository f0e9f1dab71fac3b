"""The peer bus over MQTT (aiomqtt, MQTT 3.1.1: amqtt speaks nothing newer).

``MqttBus`` is an async context manager owning one background task, in its ``TaskSupervisor``:
the session loop, which connects with capped, jittered exponential back-off (``Backoff``),
re-subscribes on every
connect, publishes a retained ``online`` status (with an ``offline`` will), sends the QoS 1
messages queued while disconnected, and feeds every delivery to ``PeerBusBase.receive``. If that
task crashes, the bus's user is cancelled at once and leaving the bus raises ``BusError``
naming the cause. The ``online`` status and the will are signed like every other message.

Typical use::

    key = load_private_key(run / "uav2.key")  # companion.adapters.fleet_keys
    roster = load_roster(run / "roster.toml")
    async with MqttBus(broker.url, "three_areas", 2, private_key=key, roster=roster) as bus:
        await bus.wait_connected(timeout_s=5)
        await bus.publish_obstacles(cells)
        async for inbound in bus.messages():
            ...
"""

from __future__ import annotations

import asyncio
import logging
import random
from collections import deque
from types import TracebackType
from typing import Any, Self

import aiomqtt

from companion.adapters.broker_auth import tracker_client_id
from companion.adapters.broker_url import parse_broker_url
from companion.adapters.mqtt_client import GuardedClient
from companion.adapters.peer_bus import PeerBusBase
from companion.adapters.supervisor import TaskSupervisor
from companion.errors import BusError, ConfigError
from companion.protocol.peer_wire import UavStatusMsg

log = logging.getLogger(__name__)

#: CONNACK refusals no retry can fix: MQTT 3.1.1's "bad user name or password" (4) and "not
#: authorised" (5), and the MQTT 5 reason codes paho maps them to (0x86, 0x87).
_REFUSED_FOR_GOOD = frozenset({4, 5, 0x86, 0x87})
#: Deliveries aiomqtt may hold before our receive path has judged them.
MAX_QUEUED_INCOMING = 4096
#: How long the goodbye (the ``offline`` status) may take when the bus closes.
GOODBYE_TIMEOUT_S = 2.0


#: The reconnect delay's cap. The broker is on the fleet's LAN (or this machine): once it is
#: back, every tracker must hear it again within 2 s (docs/architecture.md, T5), so no wait
#: between two attempts may be much longer than a second, however long the outage was.
BACKOFF_MAX_S = 1.0


class Backoff:
    """Reconnect delays: doubling from ``initial_s`` up to ``max_s``, each drawn in its upper
    half at random, so a fleet that lost its broker together does not reconnect in lockstep.

    Args:
        initial_s: the first delay's top.
        max_s: no delay is longer.
        rng: the jitter's source (seeded in tests).
    """

    def __init__(self, initial_s: float, max_s: float, rng: random.Random | None = None) -> None:
        if not 0 < initial_s <= max_s:
            raise ConfigError("bus", "backoff", "need 0 < backoff_initial_s <= backoff_max_s")
        self.initial_s = initial_s
        self.max_s = max_s
        self._rng = rng or random.Random()
        self._top_s = initial_s

    def next_delay_s(self) -> float:
        """The wait before the next attempt (and the one after it doubles, up to the cap)."""
        delay_s = self._top_s * self._rng.uniform(0.5, 1.0)
        self._top_s = min(self._top_s * 2, self.max_s)
        return delay_s

    def reset(self) -> None:
        """A session was served: the next outage starts from ``initial_s`` again."""
        self._top_s = self.initial_s


#: Deliveries judged between two yields to the event loop (a flood costs the setpoint stream at
#: most this many judgements, tens of microseconds each, per wait).
YIELD_EVERY = 32


class MqttBus(PeerBusBase):
    """The real peer bus over aiomqtt.

    Args:
        url: ``mqtt://[user:pass@]host:port``.
        mission: mission name.
        sysid: our sysid.
        username: broker user (overrides the URL's).
        password: broker password (overrides the URL's).
        keepalive_s: MQTT keepalive; the broker publishes the will after ~1.5x this of silence.
        backoff_initial_s: first reconnect delay.
        backoff_max_s: reconnect delay cap (doubling in between, jittered: ``Backoff``).
        publish_timeout_s: how long one publish may wait for the client.
        outbox_size: QoS 1 messages kept while disconnected (oldest dropped beyond).
        **kwargs: see ``PeerBusBase``.

    Attributes:
        client_id: this bus's MQTT client id, unguessable (``broker_auth.tracker_client_id``).
        connects: successful connections so far (a reconnect makes it > 1).
        last_error: the last connection error, in words.
        refused: why the broker refused our very first session (credentials, ACL); no retry
            then.
        drops: as ``PeerBusBase``'s, plus ``transport_queue_full``: deliveries aiomqtt discarded
            because ``MAX_QUEUED_INCOMING`` were waiting for our receive path.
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
        backoff_max_s: float = BACKOFF_MAX_S,
        publish_timeout_s: float = 5.0,
        outbox_size: int = 1000,
        **kwargs: Any,
    ) -> None:
        super().__init__(mission, sysid, **kwargs)
        self.address = parse_broker_url(url)
        self.url = url
        self.client_id = tracker_client_id(mission, sysid, self.epoch)
        self._username = username if username is not None else self.address.username
        self._password = password if password is not None else self.address.password
        self._backoff = Backoff(backoff_initial_s, backoff_max_s)
        self.keepalive_s = keepalive_s
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.publish_timeout_s = publish_timeout_s
        self.connects = 0
        self.last_error: str | None = None
        self.refused: str | None = None
        self._client: aiomqtt.Client | None = None
        self._connected = asyncio.Event()
        self._settled = asyncio.Event()  # set on every connect and on a refusal
        self._outbox: deque[tuple[str, bytes, int, bool]] = deque(maxlen=outbox_size)
        self._online_payload = b""
        self._tasks: TaskSupervisor[BusError] = TaskSupervisor(
            f"bus {sysid}",
            lambda name, exc: BusError(f"bus {sysid}: {name} crashed: {type(exc).__name__}: {exc}"),
            lambda _error: None,  # the TaskGroup cancels the bus's user; leaving raises it
        )
        self._open = False
        # this bus's own logger for aiomqtt (not registered with logging, so not shared by
        # another bus of the same sysid), handing what it keeps to the module's logger
        self._client_log = logging.Logger(f"{__name__}.client{sysid}")
        self._client_log.parent = log
        self._client_log.addFilter(_CountDiscards(self))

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
            BusError: none within ``timeout_s`` (carries the last connection error), or the
                broker refused our credentials.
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
        if self._open:
            raise RuntimeError("MqttBus is not re-entrant")
        await self._begin()
        try:
            await self._tasks.open()
        except BaseException:
            await self._end()
            raise
        self._open = True
        self._tasks.start("session loop", self._sessions())
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            await self._say_goodbye(exc)
        finally:
            self._open = False
            try:
                await self._tasks.aclose()
            finally:
                await self._end()

    async def _say_goodbye(self, exc: BaseException | None) -> None:
        client = self._client
        if client is None or not self.connected:
            return
        # a clean DISCONNECT suppresses the will, so publish "offline" ourselves; a cancelled
        # owner (TaskGroup teardown, Ctrl-C) is an orderly shutdown too
        orderly = exc is None or isinstance(exc, asyncio.CancelledError)
        reason = "shutdown" if orderly else f"error: {type(exc).__name__}"
        msg = UavStatusMsg(**self._stamp(), status="offline", reason=reason[:64])
        topic = self.topics.status(self.sysid)
        payload = self._wire(topic, msg)
        self._log_line("out", topic, payload, 1, True, None)
        try:
            async with asyncio.timeout(GOODBYE_TIMEOUT_S):
                await client.publish(topic, payload, qos=1, retain=True)
        except (aiomqtt.MqttError, TimeoutError) as err:
            log.warning("bus %d: could not publish offline status: %s", self.sysid, err)

    def _make_client(self) -> aiomqtt.Client:
        # the will is rebuilt per connect: its seq is reserved right after this session's
        # "online", so receivers see it as the newer status of the two
        online = UavStatusMsg(**self._stamp(), status="online")
        will = UavStatusMsg(**self._stamp(), status="offline", reason="lost")
        status_topic = self.topics.status(self.sysid)
        self._online_payload = self._wire(status_topic, online)
        return GuardedClient(
            self.address.host,
            self.address.port,
            username=self._username,
            password=self._password,
            identifier=self.client_id,
            protocol=aiomqtt.ProtocolVersion.V311,
            will=aiomqtt.Will(status_topic, self._wire(status_topic, will), qos=1, retain=True),
            clean_session=True,
            keepalive=self.keepalive_s,
            timeout=self.publish_timeout_s,
            # aiomqtt's own queue, ahead of our per-kind ones: bounded too, so a flood faster
            # than the reader costs memory up to here and is then discarded by aiomqtt
            max_queued_incoming_messages=MAX_QUEUED_INCOMING,
            logger=self._client_log,
        )

    async def _sessions(self) -> None:
        """Connect, serve one session, back off, repeat, until a refusal or the bus closes."""
        while True:
            client = self._make_client()
            try:
                async with client:
                    await self._open_session(client)
                    self._backoff.reset()
                    await self._flush_outbox(client)
                    await self._read(client)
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
            await asyncio.sleep(self._backoff.next_delay_s())

    async def _open_session(self, client: aiomqtt.Client) -> None:
        for topic_filter in self.topics.subscriptions():
            await client.subscribe(topic_filter, qos=1)
        topic = self.topics.status(self.sysid)
        self._log_line("out", topic, self._online_payload, 1, True, None)
        await client.publish(topic, self._online_payload, qos=1, retain=True)
        self._client = client
        self.connects += 1
        self._connected.set()
        self._settled.set()
        log.info("bus %d: connected to %s", self.sysid, self.url)

    async def _read(self, client: aiomqtt.Client) -> None:
        handled = 0
        async for message in client.messages:
            try:
                self.receive(str(message.topic), _as_bytes(message.payload), message.retain)
            except Exception:  # one bad delivery must not take the bus down
                log.exception("bus %d: failed to handle a message", self.sysid)
                self.count_drop("handler_error")
            handled += 1
            if handled % YIELD_EVERY == 0:
                # aiomqtt's queue hands over what is waiting without suspending: a flood's
                # backlog would be judged in one go while the setpoint stream waits
                await asyncio.sleep(0)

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


class _CountDiscards(logging.Filter):
    """aiomqtt warns once per delivery it discards from its full queue: count, do not log.

    A flood would otherwise cost a log line per message; the count is the bus's
    ``transport_queue_full`` drop.
    """

    def __init__(self, bus: MqttBus) -> None:
        super().__init__()
        self._bus = bus

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage().startswith("Message queue is full"):
            self._bus.count_drop("transport_queue_full")
            return False
        return True


def _as_bytes(payload: object) -> bytes:
    if isinstance(payload, bytes | bytearray):
        return bytes(payload)
    return b"" if payload is None else str(payload).encode("utf-8")


def _refused_for_good(exc: aiomqtt.MqttError) -> bool:
    # aiomqtt raises its MqttConnectError (a MqttCodeError) for a refused CONNACK
    if not isinstance(exc, aiomqtt.MqttCodeError):
        return False
    rc = getattr(exc, "rc", None)
    return getattr(rc, "value", rc) in _REFUSED_FOR_GOOD
